#!/usr/bin/env python3
"""What the live loop costs SAC: the same online run (examples/policy/online.py,
Reacher-v5) with the simulated teacher and with a live studio whose rater is
a script answering each queued window at once through the studio's API (the
same thresholds), back to back. The difference is the studio teacher's
overhead (its background thread, the submits and the long polls) plus the
studio process itself; the reward updates differ only in when ratings land.

    R4_BIN=target/release/r4 python3 bench/live_overhead.py --steps 3000

Prints both runs' seconds and steps per second, and the latencies the job
measured (push to first rating, with a rater that answers at once).
"""

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

import r4.studio

ROOT = Path(__file__).resolve().parents[1]
BINS = [-60, -55, -50, -45, -40, -35, -30, -25, -20, -15, -10, -5]


def auto_rater(studio, project: Path, stop: threading.Event, classes: int) -> None:
    """Rates every window in the live queue at once, by its true return
    (read from the batch files) binned as the simulated teacher bins it,
    clipped to the studio's classes."""
    c = studio.client()
    while not stop.is_set():
        req = urllib.request.Request(c.url + "/api/next?strategy=queue&rater=bench",
                                     headers={"X-R4-Token": c.token})
        with urllib.request.urlopen(req, timeout=30) as r:
            t = json.loads(r.read())["traj"]
        if t is None:
            time.sleep(0.05)
            continue
        g = None
        for line in (project / "live" / "index.jsonl").read_text().splitlines():
            b = json.loads(line)
            if b["first"] <= t < b["first"] + b["count"]:
                with np.load(project / "live" / b["file"]) as z:
                    g = float(z["true_return"][t - b["first"]])
        k = min(int(np.searchsorted(BINS, g, side="right")), classes - 1)
        body = json.dumps({"traj": t, "rating": k, "rater": "bench"}).encode()
        req = urllib.request.Request(c.url + "/api/rate", data=body, method="POST",
                                     headers={"X-R4-Token": c.token, "Content-Type": "application/json"})
        urllib.request.urlopen(req, timeout=30).read()


def run(args: list, out: Path) -> dict:
    subprocess.run([sys.executable, str(ROOT / "examples/policy/online.py"), *args, "--out", str(out)],
                   check=True, stdout=subprocess.DEVNULL, cwd=ROOT / "examples/policy")
    return json.loads((out / "runs" / "r4_seed0.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=3000)
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    common = ["--env", "Reacher-v5", "--methods", "r4", "--seeds", "0", "--steps", str(a.steps), "--budget", "20",
              "--per-round", "5", "--gaps", "300", "--reward-steps", "300", "--eval-every", str(a.steps),
              "--eval-episodes", "2", "--final-episodes", "2", "--switch-at", "0", "--update-every", "1000000"]
    sim = run(common + ["--run", "r4", "0"], tmp / "sim")
    project = tmp / "project"
    classes = len(BINS) + 1
    studio = r4.studio.launch(project, classes=classes)
    stop = threading.Event()
    rater = threading.Thread(target=auto_rater, args=(studio, project, stop, classes), daemon=True)
    rater.start()
    try:
        live = run(common + ["--teacher", "studio", "--studio", str(project)], tmp / "live")
    finally:
        stop.set()
        studio.stop()
    last = live["updates"][-1]
    out = {"steps": a.steps,
           "simulated": {"seconds": sim["seconds"], "steps_per_second": round(a.steps / sim["seconds"], 1),
                         "updates": len(sim["updates"])},
           "studio": {"seconds": live["seconds"], "steps_per_second": round(a.steps / live["seconds"], 1),
                      "updates": len(live["updates"]), "labels": last["labels"],
                      "latency_median_s": last.get("latency_median")},
           "overhead": round(live["seconds"] / sim["seconds"] - 1, 3)}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
