"""The live loop end to end: SAC asks a live studio, a person (headless
Chromium) rates, the job learns from the ratings.

Run by scripts/python-tests.sh in the test environment (the r4 wheel,
Gymnasium's MuJoCo, Stable-Baselines3, selenium) after Chromium is
installed. Environment: R4_BIN, R4_STUDIO_SCREENSHOTS, CHROMIUM, CHROMEDRIVER.

1. `r4 studio --live` starts on an empty project;
2. `examples/policy/online.py --teacher studio` runs SAC on Reacher-v5 and
   sends its query windows as they are chosen;
3. the rater, in the browser, rates each window the queue shows by pressing
   the key a hidden threshold of the window's true return gives (the
   terciles of its round's returns; the true return is read from the batch
   files, never shown on the page);
4. half-way the studio is killed with SIGKILL and started again on the same
   port: the job goes on, the page reloads, nothing is lost;
5. the job ends having received every rating, with its reward trained on
   them and written back to its replay buffer; the studio's journal holds
   exactly the ratings pressed.

It prints the push-to-rating latency the job measured and SAC's steps per
second, and saves a screenshot of the live queue.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from studio_browser import SHOTS, browser, log, press, shown, text, wait  # noqa: E402

import r4.studio  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TOKEN = "livelooptoken0123456789abcdef012"
BUDGET = 15



def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def hidden_classes(project: Path) -> dict:
    """The class the rater gives each live trajectory: thresholds of its true
    return at the terciles of its batch's returns (early windows of a
    learning policy are all poor; within a round they still differ)."""
    out = {}
    for first, returns in batches(project):
        for row, g in enumerate(returns):
            rank = int(np.sum(returns < g))
            out[first + row] = (rank * 3 // len(returns), float(g))
    return out


def batches(project: Path) -> list:
    """(first trajectory, true returns) of each batch, from the batch files."""
    out = []
    index = project / "live" / "index.jsonl"
    if not index.exists():
        return out
    for line in index.read_text().splitlines():
        try:
            b = json.loads(line)
        except ValueError:
            continue
        with np.load(project / "live" / b["file"]) as z:
            out.append((b["first"], np.asarray(z["true_return"], np.float64)))
    return out


def main():
    tmp = Path(tempfile.mkdtemp())
    project, out = tmp / "project", tmp / "runs"
    port = free_port()
    studio = r4.studio.launch(project, port=port, token=TOKEN, classes=3)
    log("studio at", studio.base)
    job_log = open(tmp / "job.log", "w")
    t_job = time.time()
    job = subprocess.Popen(
        [sys.executable, str(ROOT / "examples/policy/online.py"), "--env", "Reacher-v5", "--teacher", "studio",
         "--studio", str(project), "--methods", "r4", "--seeds", "0", "--steps", "4000",
         "--budget", str(BUDGET), "--per-round", "5", "--gaps", "300", "--window", "50",
         "--reward-steps", "300", "--update-every", "200", "--eval-every", "1500", "--eval-episodes", "2",
         "--final-episodes", "2", "--out", str(out)],
        stdout=job_log, stderr=subprocess.STDOUT, cwd=ROOT / "examples/policy")
    driver = browser()
    pressed = {}
    try:
        driver.get(studio.url)
        wait(driver, lambda d: d.execute_script("return document.getElementById('strategy').value") == "queue",
             "the live queue to be the page's order")
        restarted = False
        shot = False
        while len(pressed) < BUDGET:
            wait(driver, lambda d: shown(d) is not None and shown(d) not in pressed,
                 f"window {len(pressed) + 1} to arrive", timeout=90)
            i = shown(driver)
            c, g = hidden_classes(project)[i]
            key = str(c + 1)
            if not shot:
                driver.save_screenshot(os.path.join(SHOTS, "live-queue.png"))
                shot = True
            before = text(driver, "rated-count")
            press(driver, key)
            wait(driver, lambda d: "saved" in text(d, "saved") and text(d, "rated-count") != before,
                 f"rating {len(pressed) + 1} to be saved")
            pressed[i] = int(key) - 1
            log(f"rated window {i} (true return {g:.1f}) with key {key}")
            if len(pressed) == 7 and not restarted:
                restarted = True
                studio.proc.send_signal(signal.SIGKILL)
                studio.proc.wait(timeout=30)
                log("killed the studio with SIGKILL")
                time.sleep(1.0)
                studio = r4.studio.launch(project, port=port, token=TOKEN)
                driver.get(studio.url)
                wait(driver, lambda d: text(d, "rated-count") == "7", "7 ratings after the restart")
                log("restarted: 7 ratings kept")
        code = job.wait(timeout=300)
        job_log.close()
        log_text = (tmp / "job.log").read_text()
        if code != 0:
            raise SystemExit("the job failed:\n" + log_text)
        run = json.loads((out / "runs" / "r4_seed0.json").read_text())
        last = run["updates"][-1]
        assert last["labels"] == BUDGET, (last, log_text)
        assert last["loss"] is not None, last
        assert last["pending"] == 0 and last["errors"] == 0, last
        state = studio.client().state()
        assert state["rated"] == BUDGET, state
        answers = studio.client().ratings(0)["ratings"]
        assert {r["traj"]: r["rating"] for r in answers} == pressed, (answers, pressed)
        secs = time.time() - t_job
        log(f"job: {run['steps']} SAC steps in {run['seconds']:.1f} s "
            f"({run['steps'] / run['seconds']:.0f} steps/s including evaluation); "
            f"median push-to-rating latency {last['latency_median']:.2f} s; "
            f"{BUDGET} ratings, all received; whole loop {secs:.0f} s")
        driver.save_screenshot(os.path.join(SHOTS, "live-done.png"))
    finally:
        driver.quit()
        if job.poll() is None:
            job.kill()
        studio.stop()
    log("ok; screenshots in", SHOTS)


if __name__ == "__main__":
    sys.exit(main())
