"""r4.train: the model `r4 train` makes, bit for bit; options; progress;
Ctrl-C."""

from __future__ import annotations

import _thread
import gc
import json
import signal
import threading
import time

import numpy as np
import pytest

import r4
from conftest import run, synthetic


SETTINGS = [
    ({"steps": 40, "hidden": [16, 8], "ensemble": 2, "seed": 5, "threads": 1},
     ["--steps", "40", "--hidden", "16,8", "--ensemble", "2", "--seed", "5", "--threads", "1"]),
    ({"steps": 30, "linear": True, "loss": "bt", "ensemble": 1, "threads": 2, "l2": 1e-3},
     ["--steps", "30", "--linear", "--loss", "bt", "--ensemble", "1", "--threads", "2", "--l2", "0.001"]),
    ({"steps": 30, "hidden": [8], "soft_rank": "sinkhorn", "ensemble": 1, "val_frac": 0.25,
      "eval_every": 10, "normalize": False, "per_class": 2},
     ["--steps", "30", "--hidden", "8", "--soft-rank", "sinkhorn", "--ensemble", "1",
      "--val-frac", "0.25", "--eval-every", "10", "--no-normalize", "--per-class", "2"]),
    ({"steps": 20, "hidden": [8], "soft_rank": "sinkhorn-zscore", "loss": "rmse-logistic", "ensemble": 1},
     ["--steps", "20", "--hidden", "8", "--soft-rank", "sinkhorn-zscore", "--loss", "rmse-logistic",
      "--ensemble", "1"]),
    ({"steps": 20, "hidden": [8], "loss": "rmse-bt", "ensemble": 1, "l2": 1e-2},
     ["--steps", "20", "--hidden", "8", "--loss", "rmse-bt", "--ensemble", "1", "--l2", "0.01"]),
    ({"steps": 20, "hidden": [8], "loss": "rmse-bt", "pair_weight": 0.25, "ensemble": 1, "l2": 1e-2},
     ["--steps", "20", "--hidden", "8", "--loss", "rmse-bt", "--pair-weight", "0.25", "--ensemble", "1",
      "--l2", "0.01"]),
    ({"steps": 25, "hidden": [8], "loss": "rbrl", "ensemble": 2, "gamma": 0.99, "bootstrap": True},
     ["--steps", "25", "--hidden", "8", "--loss", "rbrl", "--ensemble", "2", "--gamma", "0.99",
      "--bootstrap"]),
    ({"steps": 20, "hidden": [8, 8], "loss": "rbrl", "activation": "leaky-relu",
      "output_activation": "tanh", "ensemble": 3},
     ["--steps", "20", "--hidden", "8,8", "--loss", "rbrl", "--activation", "leaky-relu",
      "--output-activation", "tanh", "--ensemble", "3"]),
    ({"steps": 20, "hidden": [8], "output_activation": "softplus", "ensemble": 2},
     ["--steps", "20", "--hidden", "8", "--output-activation", "softplus", "--ensemble", "2"]),
    ({"steps": 20, "hidden": [8], "per_class": 3, "within_class": "predicted", "lr_decay": True,
      "ensemble": 1},
     ["--steps", "20", "--hidden", "8", "--per-class", "3", "--within-class", "predicted",
      "--lr-decay", "--ensemble", "1"]),
]


@pytest.mark.parametrize("opts,flags", SETTINGS)
def test_same_model_as_r4_train(opts, flags, arm_npz, r4_bin, tmp_path):
    out = tmp_path / "cli.r4"
    run([r4_bin, "train", "--data", arm_npz, "--out", out, "--quiet", *flags])
    data = r4.Dataset.load(arm_npz)
    trained = r4.train(data, progress=False, **opts)
    assert trained.to_bytes() == out.read_bytes()
    cli_report = json.loads((tmp_path / "cli.r4.report.json").read_text())
    rep = trained.report
    assert set(rep) == set(cli_report)
    assert rep["final"] == cli_report["final"]
    assert rep["train"]["config"] == cli_report["train"]["config"]
    assert rep["train"]["best_step"] == cli_report["train"]["best_step"]
    assert rep["model"] is None and rep["data"] is None
    # The reports name settings as the CLI does.
    cfg = rep["train"]["config"]
    assert cfg["loss"] == opts.get("loss", "rmse-bt")
    # Without `l2`, both chose λ with the default search, and report its time.
    assert ("l2_choice" in rep) == ("l2" not in opts)
    assert rep.get("l2_choice") == cli_report.get("l2_choice")
    assert ("search_seconds" in rep) == ("l2" not in opts) == ("search_seconds" in cli_report)
    if "l2_choice" in rep and "skipped" not in rep["l2_choice"]:
        # How decisive the search was: the next best candidate, and the lead.
        c = rep["l2_choice"]
        chosen_acc = c["validation_accuracy"][c["grid"].index(c["chosen"])]
        assert c["runner_up"]["lead"] >= 0
        assert abs(c["runner_up"]["accuracy"] + c["runner_up"]["lead"] - chosen_acc) < 1e-12
    assert cfg["soft_rank"] == opts.get("soft_rank", "pav-l2")
    assert cfg["hidden"] == ([] if opts.get("linear") else opts.get("hidden", [100, 100]))
    inspect = json.loads(run([r4_bin, "inspect", out, "--json"]).stdout)
    assert inspect["activation"] == opts.get("activation", "relu")
    # The default search chooses the output too, unless it is given (or
    # `l2` is, or the reward is linear).
    out_act = rep.get("l2_choice", {}).get("chosen_output", opts.get("output_activation", "linear"))
    if "l2" in opts or "output_activation" in opts or opts.get("linear"):
        assert "chosen_output" not in rep.get("l2_choice", {})
    assert inspect["output_activation"] == out_act
    # Every trained model records its loss and reward statistics: version 4.
    assert inspect["format_version"] == 4
    assert inspect["loss"] == cfg["loss"] == trained.model.info["loss"]
    stats, rep_stats = trained.model.info["reward_stats"], rep["reward_stats"]
    for k in ["mean", "std", "fraction_positive"]:
        assert stats[k] == pytest.approx(rep_stats[k], rel=1e-6, abs=1e-7)
        assert inspect["reward_stats"][k] == pytest.approx(stats[k], rel=1e-6)
    assert trained.model.info["activation"] == inspect["activation"]
    assert inspect["soft_rank"]["kind"] == cfg["soft_rank"]


def test_arrays_and_file_train_alike(arm_npz):
    data = r4.Dataset.load(arm_npz)
    a = data.to_arrays()
    again = r4.Dataset(a["obs"], a["act"], a["ratings"], a["lengths"], a["true_return"])
    t1 = r4.train(data, steps=20, hidden=[8], ensemble=1, progress=False)
    t2 = r4.train(again, steps=20, hidden=[8], ensemble=1, progress=False)
    assert t1.to_bytes() == t2.to_bytes()


def test_test_set_and_save(tmp_path):
    obs, act, ratings, lengths, ret = synthetic(n=60, seed=1)
    train = r4.Dataset(obs[:40], act[:40], ratings[:40], lengths[:40], ret[:40])
    test = r4.Dataset(obs[40:], act[40:], ratings[40:], lengths[40:], ret[40:])
    t = r4.train(train, test, steps=50, hidden=[16], ensemble=1, progress=False)
    assert t.report["final"]["test"]["tau_b"] is not None
    assert t.report["train"]["history"][-1]["test"] is not None
    p, rp = tmp_path / "m.r4", tmp_path / "m.report.json"
    t.save(p, report=rp)
    assert p.read_bytes() == t.to_bytes()
    assert json.loads(rp.read_text())["model_bytes"] == len(t.to_bytes())
    assert r4.Model.load(p).info["trajectories"] == 40


def test_progress_callback():
    obs, act, ratings, lengths, _ = synthetic(seed=2)
    data = r4.Dataset(obs, act, ratings, lengths)
    seen = []
    r4.train(data, steps=30, hidden=[8], ensemble=2, eval_every=10, l2=0,
             progress=lambda done, total, msg: seen.append((done, total, msg)))
    assert seen and seen[-1][0] == seen[-1][1] == 60
    assert all(b[0] >= a[0] for a, b in zip(seen, seen[1:]))
    assert any("loss" in m for _, _, m in seen)


def test_progress_error_stops_training():
    obs, act, ratings, lengths, _ = synthetic(seed=2)
    data = r4.Dataset(obs, act, ratings, lengths)

    def boom(done, total, msg):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        r4.train(data, steps=100_000, hidden=[8], ensemble=1, progress=boom)


@pytest.mark.parametrize("search", [{}, {"l2_choose": [0, 0.1]}], ids=["train", "l2_search"])
def test_ctrl_c_stops_promptly(search):
    obs, act, ratings, lengths, _ = synthetic(seed=3)
    data = r4.Dataset(obs, act, ratings, lengths)
    # Ctrl-C as Python's own handler delivers it, pressed again every 2 s
    # while the training runs (at most 5 times): Python ignores a
    # KeyboardInterrupt raised while a finalizer runs, so one press can be
    # lost on a busy machine, and a person would press again. Garbage is
    # collected first, so that few finalizers are left to run.
    gc.collect()
    done = threading.Event()

    def press_until_done():
        for _ in range(5):
            if done.wait(0.5 if _ == 0 else 2.0):
                return
            _thread.interrupt_main()

    def on_sigint(signum, frame):
        if not done.is_set():
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_sigint)
    presser = threading.Thread(target=press_until_done)
    presser.start()
    start = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            try:
                # Tens of minutes of work if the interrupt were ignored
                # (inside the λ search's first candidate, for l2_search).
                r4.train(data, steps=10_000_000, hidden=[64, 64], ensemble=1, progress=False,
                         **search)
            finally:
                done.set()
    finally:
        done.set()
        presser.join()
        signal.signal(signal.SIGINT, previous)
    assert time.monotonic() - start < 120


def _search_as_cli(r4_bin, arm_npz, tmp_path, cli_flags, ensemble=1, **search):
    """`r4 train --l2-choose 0,0.01,1 CLI_FLAGS` and `r4.train(l2_choose=..., **search)`
    on the same data and settings: the same model bytes and the same
    `l2_choice`, returned with the progress calls of the Python run."""
    out = tmp_path / "cli.r4"
    run([r4_bin, "train", "--data", arm_npz, "--out", out, "--quiet", "--steps", "20",
         "--hidden", "8", "--ensemble", str(ensemble), "--l2-choose", "0,0.01,1",
         "--output-activation", "linear", *cli_flags])
    seen = []
    trained = r4.train(r4.Dataset.load(arm_npz), steps=20, hidden=[8], ensemble=ensemble,
                       l2_choose=[0, 0.01, 1], output_activation="linear",
                       progress=lambda done, total, msg: seen.append((done, total, msg)),
                       **search)
    assert trained.to_bytes() == out.read_bytes()
    choice = trained.report["l2_choice"]
    assert choice == json.loads((tmp_path / "cli.r4.report.json").read_text())["l2_choice"]
    return trained, choice, seen


def test_l2_choose_is_r4_train_l2_choose(arm_npz, r4_bin, tmp_path):
    trained, choice, seen = _search_as_cli(r4_bin, arm_npz, tmp_path, ["--l2-splits", "1"],
                                           l2_splits=1)
    assert choice["grid"] == [0, 0.01, 1] and len(choice["validation_accuracy"]) == 3
    assert choice["chosen"] in choice["grid"]
    assert trained.report["train"]["config"]["l2"] == pytest.approx(choice["chosen"])
    # Progress counts the search's trainings too (three of a quarter of the
    # 20 steps, the best two on to half of them), then the model's.
    assert seen[-1][0] == seen[-1][1] == 3 * 5 + 2 * 5 + 20
    # Every candidate's result reaches the callback exactly once a rung, in
    # grid order, however fast the search runs between two polls.
    results = [m for _, _, m in seen if "validation pairwise accuracy" in m]
    assert [m.split(":")[0] for m in results[:3]] == ["λ = 0", "λ = 0.01", "λ = 1"]
    assert all(m.endswith("after 5 steps") for m in results[:3])
    kept = [m.split(":")[0] for m in results[3:]]
    assert len(kept) == 2 and kept == sorted(kept, key=["λ = 0", "λ = 0.01", "λ = 1"].index)
    assert all(m.endswith("after 10 steps") for m in results[3:])
    assert [f"λ = {k['l2']:g}" for k in choice["halving"]["kept"]] == kept


def test_l2_splits_is_r4_train_l2_splits(arm_npz, r4_bin, tmp_path):
    _, choice, seen = _search_as_cli(r4_bin, arm_npz, tmp_path, ["--l2-splits", "2"],
                                     l2_splits=2)
    data = r4.Dataset.load(arm_npz)
    assert choice["splits"] == 2
    assert seen[-1][0] == seen[-1][1] == 3 * 2 * 5 + 2 * 2 * 5 + 20
    results = [m for _, _, m in seen if "validation pairwise accuracy" in m]
    assert [m.split(":")[0] for m in results[:6]] == [
        f"split {k}/2, λ = {l2}" for k in (1, 2) for l2 in ("0", "0.01", "1")]
    assert len(results) == 6 + 4
    # Two splits are the plain l2_choose search.
    two = r4.train(data, steps=20, hidden=[8], ensemble=1, l2_choose=[0, 0.01, 1],
                   l2_splits=2, output_activation="linear", progress=False)
    plain = r4.train(data, steps=20, hidden=[8], ensemble=1, l2_choose=[0, 0.01, 1],
                     output_activation="linear", progress=False)
    assert two.report["l2_choice"] == plain.report["l2_choice"]
    assert plain.report["l2_choice"]["splits"] == 2


def test_l2_members_is_r4_train_l2_members(arm_npz, r4_bin, tmp_path):
    _, choice, seen = _search_as_cli(r4_bin, arm_npz, tmp_path, ["--l2-members", "1"],
                                     ensemble=2, l2_members=1)
    data = r4.Dataset.load(arm_npz)
    assert choice["members"] == 1
    # Three single-member trainings (a quarter of the steps, the best two on
    # to half) on each of two splits, then the two members of the model.
    assert seen[-1][0] == seen[-1][1] == 3 * 2 * 5 + 2 * 2 * 5 + 2 * 20
    # The single-model search is the one a 1-member model makes.
    single = r4.train(data, steps=20, hidden=[8], ensemble=1, l2_choose=[0, 0.01, 1],
                      output_activation="linear", progress=False)
    assert single.report["l2_choice"] == choice


@pytest.mark.parametrize("opts,kind", [
    ({"l2_choose": []}, r4.ConfigError),
    ({"l2_choose": [0, 0.1], "l2_members": 0}, r4.ConfigError),
    ({"l2_choose": [0, 0.1], "l2_members": 257}, r4.ConfigError),
    ({"l2_members": 1, "l2": 0.1}, r4.ConfigError),
    ({"l2_choose": [0, -1]}, r4.ConfigError),
    ({"l2_choose": [float("nan")]}, r4.ConfigError),
    ({"l2_choose": "0.1"}, r4.ConfigError),
    ({"l2_choose": [0, 0.1], "l2": 0.1}, r4.ConfigError),
    ({"l2_choose": [0, 0.1], "l2_splits": 0}, r4.ConfigError),
    ({"l2_choose": [0, 0.1], "l2_splits": -1}, r4.ConfigError),
    ({"l2_choose": [0, 0.1], "l2_splits": "2"}, r4.ConfigError),
    ({"l2_splits": 2, "l2": 0}, r4.ConfigError),
    ({"l2_keep": -1}, r4.ConfigError),
    ({"l2_keep": "2"}, r4.ConfigError),
    ({"l2_keep": 2, "l2": 0.1}, r4.ConfigError),
    ({"output_choose": []}, r4.ConfigError),
    ({"output_choose": "softplus"}, r4.ConfigError),
    ({"output_choose": ["linear", "linear"]}, r4.ConfigError),
    ({"output_choose": ["cubic"]}, r4.ConfigError),
    ({"output_choose": ["softplus"], "l2": 0.1}, r4.ConfigError),
    ({"output_choose": ["softplus"], "output_activation": "linear"}, r4.ConfigError),
    ({"steps": 0}, r4.ConfigError),
    ({"lr": -1.0}, r4.ConfigError),
    ({"val_frac": 1.5}, r4.ConfigError),
    ({"loss": "hinge"}, r4.ConfigError),
    ({"hidden": "100"}, r4.ConfigError),
    ({"steps": True}, r4.ConfigError),
    ({"steps": "many"}, r4.ConfigError),
    ({"patience": 3}, r4.ConfigError),
    ({"pair_weight": -1.0}, r4.ConfigError),
    ({"loss": "rmse", "pair_weight": 2.0}, r4.ConfigError),
    ({"stepz": 10}, TypeError),
])
def test_bad_options(opts, kind):
    obs, act, ratings, lengths, _ = synthetic(seed=4)
    data = r4.Dataset(obs, act, ratings, lengths)
    with pytest.raises(kind) as e:
        r4.train(data, progress=False, **opts)
    assert str(e.value)


def test_mismatched_test_set():
    obs, act, ratings, lengths, _ = synthetic(seed=5)
    data = r4.Dataset(obs, act, ratings, lengths)
    other = r4.Dataset(obs[..., :3], act, ratings, lengths)
    with pytest.raises(r4.DataError, match="observation"):
        r4.train(data, other, steps=5, progress=False)


def test_state_only_needs_no_actions():
    obs, _, ratings, lengths, _ = synthetic(seed=6)
    data = r4.Dataset(obs, None, ratings, lengths)
    with pytest.raises(r4.DataError, match="state_only"):
        r4.train(data, steps=5, progress=False)
    t = r4.train(data, steps=10, hidden=[8], ensemble=1, state_only=True, progress=False)
    m = t.model
    assert m.info["state_only"]
    assert m.reward(obs[0, 0]).shape == ()
    # Actions given to a state-only model are ignored.
    assert m.reward(obs[0, 0], np.zeros(7, np.float32)) == m.reward(obs[0, 0])


def test_tqdm_bar(capsys):
    pytest.importorskip("tqdm")  # installed by python/requirements-test.txt
    obs, act, ratings, lengths, _ = synthetic(seed=9)
    data = r4.Dataset(obs, act, ratings, lengths)
    r4.train(data, steps=20, hidden=[8], ensemble=1, eval_every=10, l2=0)
    err = capsys.readouterr().err
    assert "r4 train" in err and "20/20" in err


def test_default_chooses_l2_for_r4_plus_bt(arm_npz):
    """Without `l2`, `r4.train` trains R4 plus Bradley–Terry with λ chosen
    from {0.01, 0.1} on two single-member validation splits of half the
    steps, and the output from linear and softplus with it where the
    trajectories differ in length (linear where they all have one, as the
    arm's): the search the same keywords spell out, and the model that pair
    trains by hand."""
    data = r4.Dataset.load(arm_npz)
    seen = []
    t = r4.train(data, steps=20, hidden=[8], ensemble=2,
                 progress=lambda done, total, msg: seen.append((done, total, msg)))
    c = t.report["l2_choice"]
    assert c["grid"] == [0.01, 0.1] and (c["splits"], c["members"]) == (2, 1)
    assert c["validation_steps"] == 10
    assert len(c["validation_accuracy"]) == 2 and "skipped" not in c
    assert c["outputs"] == ["linear"] and c["chosen_output"] == "linear"
    assert c["outputs_dropped"]["outputs"] == ["softplus"]
    assert "per-step offset" in c["outputs_dropped"]["why"]
    assert t.report["train"]["config"]["loss"] == "rmse-bt"
    assert t.report["train"]["config"]["output_activation"] == c["chosen_output"]
    # Four single-member trainings of 10 steps (no halving with two
    # candidates), then the two members.
    assert seen[-1][0] == seen[-1][1] == 4 * 10 + 2 * 20
    assert "halving" not in c
    spelled = r4.train(data, steps=20, hidden=[8], ensemble=2, loss="rmse-bt",
                       l2_choose=[0.01, 0.1], l2_splits=2, l2_members=1, l2_budget=0.5, l2_margin=0,
                       l2_keep=2, output_choose=["linear"], progress=False)
    by_hand = r4.train(data, steps=20, hidden=[8], ensemble=2, loss="rmse-bt",
                       l2=c["chosen"], output_activation=c["chosen_output"], progress=False)
    assert t.to_bytes() == spelled.to_bytes() == by_hand.to_bytes()
    # `l2_splits` and `l2_members` alone change the default search only.
    one = r4.train(data, steps=20, hidden=[8], ensemble=2, l2_splits=1, l2_members=2,
                   progress=False)
    c1 = one.report["l2_choice"]
    assert c1["grid"] == [0.01, 0.1] and (c1["splits"], c1["members"]) == (1, 2)
    # `l2=0, loss="rmse"` is the paper's rMSE, with no search.
    paper = r4.train(data, steps=20, hidden=[8], ensemble=2, loss="rmse", l2=0, progress=False)
    assert "l2_choice" not in paper.report
    assert paper.report["train"]["config"]["loss"] == "rmse"
    # Trajectories of several lengths: the output is chosen with λ, halved.
    obs, act, ratings, lengths, _ = synthetic(n=60, seed=4)
    varied = r4.train(r4.Dataset(obs, act, ratings, lengths), steps=20, hidden=[8], ensemble=1,
                      progress=False)
    cv = varied.report["l2_choice"]
    assert cv["outputs"] == ["linear", "softplus"] and "outputs_dropped" not in cv
    assert cv["halving"]["rung_steps"] == [5, 10]
    # A given output, or a linear reward, leaves the output out of the search.
    for opts, output in [({"output_activation": "softplus"}, "softplus"), ({"linear": True}, "linear")]:
        fixed = r4.train(data, steps=20, ensemble=1, l2_splits=1, progress=False,
                         **({"hidden": [8]} if "linear" not in opts else {}), **opts)
        assert "outputs" not in fixed.report["l2_choice"]
        assert fixed.report["train"]["config"]["output_activation"] == output


def test_output_choose_is_r4_train_output_choose(arm_npz, r4_bin, tmp_path):
    """`output_choose` searches the output with λ as `--output-choose` does:
    the same model bytes and report, every (output, λ) pair scored and
    reported, and the model the chosen pair trains by hand."""
    out = tmp_path / "cli.r4"
    run([r4_bin, "train", "--data", arm_npz, "--out", out, "--quiet", "--steps", "20",
         "--hidden", "8", "--ensemble", "1", "--l2-splits", "2",
         "--output-choose", "linear,softplus"])
    data = r4.Dataset.load(arm_npz)
    seen = []
    t = r4.train(data, steps=20, hidden=[8], ensemble=1, l2_splits=2,
                 output_choose=["linear", "softplus"],
                 progress=lambda done, total, msg: seen.append((done, total, msg)))
    assert t.to_bytes() == out.read_bytes()
    c = t.report["l2_choice"]
    assert c == json.loads((tmp_path / "cli.r4.report.json").read_text())["l2_choice"]
    assert c["outputs"] == ["linear", "softplus"]
    assert set(c["validation_accuracy_by_output"]) == {"linear", "softplus"}
    assert t.report["train"]["config"]["output_activation"] == c["chosen_output"]
    assert t.model.info["output_activation"] == c["chosen_output"]
    # 2 outputs × 2 λ × 2 splits of 5 steps, the best 2 on to 10, then the
    # model.
    assert seen[-1][0] == seen[-1][1] == 8 * 5 + 4 * 5 + 20
    results = [m.split(":")[0] for _, _, m in seen if "validation pairwise accuracy" in m]
    assert results[:8] == [f"split {k}/2, {o} output, λ = {l2}"
                           for o in ("linear", "softplus") for k in (1, 2) for l2 in ("0.01", "0.1")]
    assert len(results) == 8 + 4
    by_hand = r4.train(data, steps=20, hidden=[8], ensemble=1, l2=c["chosen"],
                       output_activation=c["chosen_output"], progress=False)
    assert by_hand.to_bytes() == t.to_bytes()


def test_default_search_falls_back_on_tiny_data():
    """Two ratings a class leave none for a validation split: the default
    search trains with λ = 0.01 and says so; a given `l2_choose` is refused."""
    obs, act, ratings, lengths, _ = synthetic(n=6, seed=7)
    data = r4.Dataset(obs, act, ratings, lengths)
    seen = []
    t = r4.train(data, steps=5, hidden=[4], ensemble=1,
                 progress=lambda done, total, msg: seen.append((done, total, msg)))
    c = t.report["l2_choice"]
    assert c["chosen"] == 0.01 and "too few ratings" in c["skipped"]
    assert t.report["train"]["config"]["l2"] == pytest.approx(0.01)
    assert any("λ not chosen" in m for _, _, m in seen)
    # The progress total counts no search that did not run.
    assert seen[-1][0] == seen[-1][1] == 5
    with pytest.raises(r4.DataError, match="too few ratings"):
        r4.train(data, steps=5, hidden=[4], ensemble=1, l2_choose=[0.01, 0.1], progress=False)


def test_one_candidate_is_not_searched(arm_npz):
    data = r4.Dataset.load(arm_npz)
    calls = []
    trained = r4.train(data, steps=20, hidden=[8], ensemble=1, l2_choose=[0.1], output_activation="linear",
                       progress=lambda done, total, msg: calls.append((done, total, msg)))
    choice = trained.report["l2_choice"]
    assert choice["skipped"].startswith("one candidate"), choice
    assert choice["chosen"] == 0.1
    # Progress counts the final training alone.
    assert {t for _, t, _ in calls} == {20}
    fixed = r4.train(data, steps=20, hidden=[8], ensemble=1, l2=0.1, progress=False)
    assert trained.to_bytes() == fixed.to_bytes()


def test_reward_statistics_and_their_warnings(arm_npz):
    data = r4.Dataset.load(arm_npz)
    # A softplus output: every step rewarded, mostly an offset.
    with pytest.warns(r4.RewardWarning, match="mostly an offset"):
        t = r4.train(data, steps=20, hidden=[8], ensemble=1, l2=0.01, output_activation="softplus",
                     progress=False)
    s = t.report["reward_stats"]
    r = t.model.reward(*[data.to_arrays()[k] for k in ("obs", "act")])
    steps = np.concatenate([r[i, :n] for i, n in enumerate(data.lengths)])
    assert s["mean"] == pytest.approx(float(steps.astype(np.float64).mean()), rel=1e-6)
    assert s["std"] == pytest.approx(float(steps.astype(np.float64).std()), rel=1e-5)
    assert s["fraction_positive"] == 1.0
    assert s["warnings"] and "offset" in s["warnings"][0]


def test_progress_without_tqdm_prints_plain_lines(arm_npz, monkeypatch, capsys):
    import builtins

    # The fallback itself: a line at every 5% reached, whatever the call rate.
    cb = r4._plain_progress()
    for done in range(0, 101):
        cb(done, 100, "loss 1.0" if done == 100 else "")
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 21 and lines[0] == "r4 train: 0% (0/100 steps)"
    assert lines[-1] == "r4 train: 100% (100/100 steps) (loss 1.0)"
    # `progress=True` without tqdm uses it.
    real = builtins.__import__

    def no_tqdm(name, *a, **k):
        if name.startswith("tqdm"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_tqdm)
    r4.train(r4.Dataset.load(arm_npz), steps=40, hidden=[8], ensemble=1, l2=0, progress=True)
    lines = [l for l in capsys.readouterr().err.splitlines() if l.startswith("r4 train: ")]
    assert lines and lines[-1].startswith("r4 train: 100% (40/40 steps)")
