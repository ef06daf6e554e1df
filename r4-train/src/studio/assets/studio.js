// r4 studio: the page. Talks to the server's /api with the token in the
// X-R4-Token header (and as ?token= where the browser loads a URL itself).
"use strict";
(function () {
  const TOKEN = document.querySelector('meta[name="r4-token"]').content;
  const $ = (id) => document.getElementById(id);
  let S = null;          // /api/state
  let cur = null;        // the trajectory shown (/api/traj/i)
  let busy = false;      // a rating or undo is being saved
  let skipped = [];      // skipped this session
  let plots = [];
  let playTimer = null;

  function q(path) { return path + (path.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(TOKEN); }

  async function api(path, body) {
    const opts = { headers: { "X-R4-Token": TOKEN } };
    if (body !== undefined) {
      opts.method = "POST";
      opts.headers["Content-Type"] = "application/json";
      opts.body = JSON.stringify(body);
    }
    const r = await fetch(path, opts);
    let data = null;
    try { data = await r.json(); } catch (e) { data = { error: "bad answer from the server" }; }
    if (!r.ok) throw new Error(data && data.error ? data.error : "HTTP " + r.status);
    return data;
  }

  function rater() { return $("rater").value.trim() || S.rater; }

  function banner(text) {
    const b = $("banner");
    if (text) { b.textContent = text; b.hidden = false; } else { b.hidden = true; }
  }

  function status(text, bad) {
    const s = $("saved");
    s.textContent = text;
    s.className = "saved" + (bad ? " error" : "");
  }

  // ---- views ----
  function showView(name) {
    for (const v of ["rate", "train", "raters", "export"]) {
      $("view-" + v).hidden = v !== name;
      $("tab-" + v).classList.toggle("active", v === name);
    }
    if (name === "raters") loadAgreement();
    if (name === "train") renderTraining(S.training);
  }
  document.querySelectorAll("nav button.tab").forEach((b) =>
    b.addEventListener("click", () => showView(b.dataset.view)));

  // ---- counts ----
  // `mine`: the current rater's own count (the state's per-rater list when
  // not given).
  function renderCounts(counts, rated, mine) {
    S.counts = counts; S.rated = rated;
    if (mine === undefined) {
      const me = (S.per_rater || []).find((p) => p[0] === rater());
      mine = me ? me[1] : 0;
    }
    const el = $("counts");
    el.innerHTML = "";
    const max = Math.max(1, ...counts);
    counts.forEach((c, k) => {
      const span = document.createElement("span");
      span.className = "count";
      span.id = "count-" + k;
      span.textContent = S.labels[k] + ": " + c;
      const bar = document.createElement("span");
      bar.className = "bar";
      bar.style.width = (60 * c / max) + "px";
      span.appendChild(bar);
      el.appendChild(span);
    });
    const total = document.createElement("span");
    total.innerHTML = 'rated <b id="rated-count">' + rated + "</b> of " + S.trajectories +
      ' (you: <b id="mine-count">' + mine + "</b>)";
    el.appendChild(total);
  }

  function renderButtons() {
    const el = $("rate-buttons");
    el.innerHTML = "";
    S.labels.forEach((label, k) => {
      const b = document.createElement("button");
      b.textContent = (k + 1) + " " + label;
      b.id = "rate-" + k;
      b.addEventListener("click", () => rate(k));
      el.appendChild(b);
    });
  }

  // ---- one trajectory ----
  async function show(i) {
    stopPlay();
    cur = await api("/api/traj/" + i + "?rater=" + encodeURIComponent(rater()));
    $("traj-index").textContent = cur.traj;
    $("traj-len").textContent = cur.len;
    const mine = cur.ratings.find((r) => r.rater === rater());
    S.labels.forEach((_, k) => $("rate-" + k).classList.toggle("current", !!mine && mine.rating === k));
    const here = $("ratings-here");
    const hidden = cur.hidden ? (cur.ratings.length ? "; " : "") + "rated by " + cur.hidden +
      " other rater" + (cur.hidden > 1 ? "s" : "") + " (hidden until you rate it)" : "";
    here.textContent = cur.ratings.length || cur.hidden
      ? (cur.ratings.length ? "rated here: " + cur.ratings.map((r) => r.rater + " → " + S.labels[r.rating]).join(", ") : "") + hidden
      : "not rated yet";
    renderPlots();
    renderPlayer();
  }

  function renderPlots() {
    plots.forEach((p) => p.destroy());
    plots = [];
    const el = $("plots");
    el.innerHTML = "";
    const xs = Array.from({ length: cur.len }, (_, t) => t);
    const chans = [];
    cur.obs.forEach((v, k) => chans.push([S.view.obs_names[k], v, "#3b6fd8"]));
    cur.act.forEach((v, k) => chans.push([S.view.act_names[k], v, "#d8693b"]));
    const width = Math.max(260, Math.min(360, Math.floor((el.clientWidth || 1000) / 3) - 20));
    for (const [name, ys, colour] of chans) {
      const div = document.createElement("div");
      div.className = "plot";
      el.appendChild(div);
      plots.push(new uPlot({
        width: width, height: 130, title: name,
        legend: { show: false },
        scales: { x: { time: false } },
        axes: [{ size: 24 }, { size: 46 }],
        series: [{}, { stroke: colour, width: 1.5 }],
      }, [xs, ys], div));
    }
  }

  // The arm of Reacher-layout observations: cos θ1, cos θ2, sin θ1, sin θ2, target x, y.
  function drawArm(t) {
    const c = $("arm"), g = c.getContext("2d");
    const o = (k) => cur.obs[k][t];
    const th1 = Math.atan2(o(2), o(0)), th2 = Math.atan2(o(3), o(1));
    const s = c.width / 2 / 0.23, cx = c.width / 2, cy = c.height / 2;
    const P = (x, y) => [cx + s * x, cy - s * y];
    const j = [0.1 * Math.cos(th1), 0.1 * Math.sin(th1)];
    const tip = [j[0] + 0.11 * Math.cos(th1 + th2), j[1] + 0.11 * Math.sin(th1 + th2)];
    g.clearRect(0, 0, c.width, c.height);
    g.strokeStyle = "#ddd"; g.beginPath(); g.arc(cx, cy, 0.21 * s, 0, 2 * Math.PI); g.stroke();
    g.fillStyle = "#d33"; const tg = P(o(4), o(5)); g.beginPath(); g.arc(tg[0], tg[1], 6, 0, 2 * Math.PI); g.fill();
    g.strokeStyle = "#2d3e50"; g.lineWidth = 7; g.lineCap = "round";
    g.beginPath(); g.moveTo(...P(0, 0)); g.lineTo(...P(j[0], j[1])); g.lineTo(...P(tip[0], tip[1])); g.stroke();
    g.fillStyle = "#5b8def"; g.beginPath(); g.arc(...P(tip[0], tip[1]), 5, 0, 2 * Math.PI); g.fill();
  }

  function setStep(t) {
    $("scrub").value = t;
    $("step-label").textContent = "step " + t + " / " + (cur.len - 1);
    if (S.view.arm) drawArm(t);
    if (S.view.frames) $("frame").src = q("/api/traj/" + cur.traj + "/frame/" + t);
  }

  function renderPlayer() {
    const v = S.view;
    const any = v.arm || v.frames || v.videos;
    $("player").hidden = !any;
    if (!any) return;
    $("arm").hidden = !v.arm;
    $("frame").hidden = !v.frames;
    $("video").hidden = !v.videos;
    if (v.videos) $("video").src = q("/api/traj/" + cur.traj + "/video");
    $("scrub").max = Math.max(0, cur.len - 1);
    setStep(0);
  }

  function stopPlay() { if (playTimer) { clearInterval(playTimer); playTimer = null; $("play").textContent = "▶"; } }
  $("play").addEventListener("click", () => {
    if (playTimer) { stopPlay(); return; }
    $("play").textContent = "❚❚";
    playTimer = setInterval(() => {
      const t = +$("scrub").value + 1;
      if (t >= cur.len) { stopPlay(); return; }
      setStep(t);
    }, 60);
  });
  $("scrub").addEventListener("input", () => { stopPlay(); setStep(+$("scrub").value); });

  // ---- rating ----
  let waitTimer = null;  // a live studio's retry while its queue is empty

  // Nothing to rate (yet): no trajectory is shown, so no key rates one.
  function showNothing(reason) {
    cur = null;
    stopPlay();
    $("traj-index").textContent = "–";
    $("traj-len").textContent = "–";
    $("ratings-here").textContent = "";
    $("player").hidden = true;
    plots.forEach((p) => p.destroy());
    plots = [];
    $("plots").innerHTML = "";
    $("reason").textContent = reason;
  }

  async function goNext(after, extraSkip) {
    if (waitTimer) { clearTimeout(waitTimer); waitTimer = null; }
    if (S.live) {
      // New trajectories arrive while people rate: refresh the count and view.
      S = await api("/api/state");
      $("traj-count").textContent = S.trajectories;
      renderPace();
    }
    const strategy = $("strategy").value;
    let url = "/api/next?strategy=" + strategy + "&rater=" + encodeURIComponent(rater());
    if (after !== undefined && after !== null) url += "&after=" + after;
    const skip = extraSkip ? skipped.concat(extraSkip) : skipped;
    if (skip.length) url += "&skip=" + skip.join(",");
    const n = await api(url);
    $("reason").textContent = n.traj === null ? n.reason : "(" + n.reason + ")";
    if (n.traj === null) {
      if (skipped.length) { skipped = []; return goNext(after); }
      if (S.live) {
        showNothing("waiting for the job's next trajectories…");
        waitTimer = setTimeout(() => goNext(after).catch((e) => status(e.message, true)), 1000);
      } else showNothing(n.reason);
      return;
    }
    await show(n.traj);
  }

  let queued = [];  // keys pressed while a rating was being saved, in order

  async function rate(k) {
    if (!cur) return;
    if (busy) {
      // Not dropped: applied, in order, to the trajectories that come next.
      queued.push(k);
      status("saving… (" + queued.length + " more queued)");
      return;
    }
    busy = true;
    status("saving…");
    try {
      const r = await api("/api/rate", { traj: cur.traj, rating: k, rater: rater() });
      status("saved ✓ (" + r.mine + " rated by you)");
      renderCounts(r.counts, r.rated, r.mine);
      skipped = skipped.filter((x) => x !== cur.traj);
      await goNext(cur.traj);
    } catch (e) {
      queued = [];
      status("NOT saved: " + e.message, true);
    } finally { busy = false; }
    if (queued.length && cur) rate(queued.shift());
    else queued = [];
  }

  async function undo() {
    if (busy) return;
    busy = true;
    try {
      const r = await api("/api/undo", { rater: rater() });
      renderCounts(r.counts, r.rated, r.mine);
      if (r.undone) {
        status("undone: " + S.labels[r.undone.rating] + " of trajectory " + r.undone.traj);
        await show(r.undone.traj);
      } else status("nothing to undo");
    } catch (e) {
      status("undo failed: " + e.message, true);
    } finally { busy = false; }
  }

  document.addEventListener("keydown", (ev) => {
    if ($("view-rate").hidden || !cur) return;
    if (ev.target && (ev.target.tagName === "INPUT" || ev.target.tagName === "SELECT")) return;
    if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
    const n = S.classes;
    // 1..9, 0 for 10, and Shift with a digit for 11..20 (by key position,
    // whatever the keyboard layout prints for it).
    const digit = /^Digit[0-9]$/.test(ev.code) ? +ev.code.slice(5) : (/^[0-9]$/.test(ev.key) ? +ev.key : null);
    const cls = digit === null ? null : (ev.shiftKey ? 10 : 0) + (digit === 0 ? 10 : digit);
    if (cls !== null && cls <= n) { ev.preventDefault(); rate(cls - 1); }
    else if (ev.key === "ArrowLeft") { ev.preventDefault(); show((cur.traj - 1 + S.trajectories) % S.trajectories); }
    else if (ev.key === "ArrowRight") { ev.preventDefault(); show((cur.traj + 1) % S.trajectories); }
    else if (ev.key === "u") { ev.preventDefault(); undo(); }
    else if (ev.key === "s") { ev.preventDefault(); skipped.push(cur.traj); goNext(cur.traj); }
  });
  $("rater").addEventListener("change", () => {
    localStorage.setItem("r4-rater", rater());
    skipped = [];
    if (cur) show(cur.traj);
  });
  $("strategy").addEventListener("change", () => localStorage.setItem("r4-strategy", $("strategy").value));

  // ---- training ----
  function fmt(x, d) { return x === null || x === undefined ? "–" : Number(x).toFixed(d === undefined ? 3 : d); }

  function renderTraining(t) {
    if (!t) return;
    S.training = t;
    const p = $("train-progress");
    p.max = Math.max(1, t.total); p.value = t.step;
    $("train-message").textContent = t.state + (t.message ? ": " + t.message : "");
    $("train-start").disabled = t.state === "running";
    const r = t.result;
    if (!r) return;
    const c = r.certificate || {};
    $("train-result").innerHTML =
      '<table id="train-table">' +
      "<tr><th>model</th><td>" + r.model + " (" + r.members + " members, " + r.steps + " steps, " + fmt(r.seconds, 1) + " s" + (r.search_seconds == null ? "" : "; λ search " + fmt(r.search_seconds, 1) + " s") + ")</td></tr>" +
      "<tr><th>trained on / held out</th><td>" + r.trained_on + " / " + r.held_out + "</td></tr>" +
      (r.l2 === undefined ? "" : '<tr><th>L2 penalty λ</th><td id="train-l2">' + r.l2 + (r.l2_choice ? (r.l2_choice.skipped ? " (not chosen: " + r.l2_choice.skipped + ")" : " (chosen from " + r.l2_choice.grid.join(", ") + " on " + r.l2_choice.splits + " validation splits)") : "") + "</td></tr>") +
      (r.output_activation === undefined ? "" : '<tr><th>output</th><td id="train-output">' + r.output_activation + (r.l2_choice && r.l2_choice.outputs_dropped ? " (not chosen: " + r.l2_choice.outputs_dropped.why + ")" : r.l2_choice && r.l2_choice.outputs ? (r.l2_choice.skipped ? " (not chosen: the first of " + r.l2_choice.outputs.join(", ") + ")" : " (chosen with λ from " + r.l2_choice.outputs.join(", ") + ")") : "") + "</td></tr>") +
      '<tr><th>held-out pairwise accuracy</th><td id="heldout-acc">' + fmt(r.held_out_pairwise_accuracy) + "</td></tr>" +
      "<tr><th>training pairwise accuracy</th><td>" + fmt(r.train_pairwise_accuracy) + "</td></tr>" +
      (S.evaluation && S.has_true_return ? "<tr><th>TAC held out / all " + r.trajectories + "</th><td>" + fmt(r.held_out_tac) + " / " + fmt(r.tac_all) + "</td></tr>" : "") +
      "<tr><th>linear-reward certificate</th><td>" + (c.error ? "not run: " + c.error : c.verdict + (c.feasible ? " (margin " + Number(c.margin).toExponential(2) + ")" : " (" + c.conflicts + " conflicting trajectories)")) + "</td></tr>" +
      "</table>";
    const img = $("train-picture");
    img.src = q("/api/" + r.picture);
    img.hidden = false;
  }

  $("train-start").addEventListener("click", async () => {
    try {
      const steps = parseInt($("steps").value, 10);
      await api("/api/train", { steps: isNaN(steps) ? null : steps });
    } catch (e) { $("train-message").textContent = "cannot train: " + e.message; }
  });
  $("train-cancel").addEventListener("click", () => api("/api/train/cancel", {}).catch(() => {}));

  function listen() {
    const es = new EventSource(q("/api/events"));
    es.addEventListener("training", (ev) => renderTraining(JSON.parse(ev.data)));
    es.onerror = () => { /* the browser reconnects by itself */ };
  }

  // ---- raters' pace ----
  function renderPace() {
    const el = $("pace");
    if (!el || !S.pace) return;
    el.textContent = S.pace
      .filter((p) => p.per_minute !== null)
      .map((p) => p.rater + ": " + p.per_minute.toFixed(1) + " ratings/min (median " + p.median_seconds.toFixed(1) + " s)")
      .join(" · ");
  }

  // ---- raters ----
  async function loadAgreement() {
    const a = await api("/api/agreement");
    const el = $("agreement");
    let h = "<p>Krippendorff's alpha (ordinal) over " + a.multiply_rated + " trajectories with two or more ratings: <b id=\"alpha\">" +
      fmt(a.alpha) + "</b></p>";
    h += "<table><tr><th>raters</th><th>both rated</th><th>Kendall's tau-b</th></tr>";
    for (const p of a.pairs) h += "<tr><td>" + esc(p.a) + " · " + esc(p.b) + "</td><td>" + p.common + "</td><td>" + fmt(p.tau_b) + "</td></tr>";
    h += "</table>";
    if (!a.pairs.length) h += "<p>Agreement needs two raters: set another name in the rater box and rate.</p>";
    h += "<h3>Largest disagreements</h3>";
    if (!a.disagreements.length) h += "<p>none</p>";
    else {
      h += "<table><tr><th>trajectory</th><th>spread</th><th>ratings</th></tr>";
      for (const d of a.disagreements)
        h += '<tr><td><a class="traj-link" data-traj="' + d.traj + '">' + d.traj + "</a></td><td>" + d.spread + "</td><td>" +
          d.ratings.map((r) => esc(r[0]) + " → " + esc(S.labels[r[1]])).join(", ") + "</td></tr>";
      h += "</table>";
    }
    el.innerHTML = h;
    el.querySelectorAll("a.traj-link").forEach((l) => l.addEventListener("click", () => {
      showView("rate"); show(+l.dataset.traj);
    }));
  }

  function esc(s) { const d = document.createElement("div"); d.textContent = String(s); return d.innerHTML; }

  // ---- export ----
  $("export-start").addEventListener("click", async () => {
    const el = $("export-result");
    try {
      const r = await api("/api/export", {});
      el.innerHTML = "<p>wrote " + r.trajectories + " rated trajectories (" + r.ratings + " ratings) to <code>" + esc(r.folder) + "</code>:</p><ul>" +
        r.files.map((f) => '<li><a href="' + q("/api/export/" + f) + '">' + f + "</a></li>").join("") + "</ul>";
    } catch (e) { el.textContent = "export failed: " + e.message; }
  });

  // ---- start ----
  async function start() {
    S = await api("/api/state");
    $("traj-count").textContent = S.trajectories;
    $("rater").value = localStorage.getItem("r4-rater") || S.rater;
    const st = localStorage.getItem("r4-strategy");
    if (st) $("strategy").value = st;
    $("steps").value = S.default_steps;
    const notes = [];
    if (S.recovery) notes.push("Journal recovery: " + S.recovery);
    for (const w of S.warnings) notes.push("Data: " + w);
    banner(notes.join("\n"));
    renderButtons();
    renderCounts(S.counts, S.rated);
    renderPace();
    if (S.live && !st) $("strategy").value = "queue";
    renderTraining(S.training);
    listen();
    await goNext();
  }
  start().catch((e) => banner("cannot start: " + e.message));
})();
