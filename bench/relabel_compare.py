#!/usr/bin/env python3
"""Relabelling throughput and single-call latency, in one run on the same
data and weights: r4 exact (the deployed, bit-identical path), r4 fast
(fused multiply-adds), ONNX Runtime (the model exported by
`r4 export --format onnx`) and PyTorch (the same weights), with 1 and 2
threads.

    python bench/relabel_compare.py [--rows 1000000] [--model reward.r4]

Without --model it trains a 12-100-100-1 model (10 observations, 2 actions,
one member) with the `r4` binary on the built-in arm data. Needs numpy,
torch and onnxruntime (python/requirements-test.txt) and the r4 package.
Prints a Markdown table; best of --repeat runs.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
import onnxruntime as ort
import torch

import r4

sys.path.insert(0, os.path.dirname(__file__))
from python_reward import torch_module  # noqa: E402


def r4_bin() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    for p in (os.environ.get("R4_BIN"), os.path.join(here, "..", "target", "release", "r4")):
        if p and os.path.exists(p):
            return p
    found = shutil.which("r4")
    if not found:
        sys.exit("build the r4 binary first: cargo build --release -p r4-train")
    return found


def best(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def per_call(f, n: int, repeat: int) -> float:
    def loop():
        for _ in range(n):
            f()
    return best(loop, repeat) / n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--model")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--single-calls", type=int, default=20_000)
    a = ap.parse_args()
    tmp = tempfile.mkdtemp()
    exe = r4_bin()
    path = a.model
    if not path:
        subprocess.run([exe, "gen", "--n", "200", "--out", f"{tmp}/d.npz"], check=True, capture_output=True)
        path = f"{tmp}/m.r4"
        subprocess.run([exe, "train", "--data", f"{tmp}/d.npz", "--out", path, "--steps", "50",
                        "--ensemble", "1", "--hidden", "100,100", "--quiet"], check=True, capture_output=True)
    onnx = f"{tmp}/m.onnx"
    subprocess.run([exe, "export", "--model", path, "--format", "onnx", "--out", onnx], check=True, capture_output=True)
    model = r4.Model.load(path)
    info = model.info
    od, ad = info["obs_dim"], info["act_dim"]
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(a.rows, od)).astype(np.float32)
    act = rng.normal(size=(a.rows, ad)).astype(np.float32)
    net = torch_module(model).eval()
    # The module takes the concatenated input, as one tensor (outside the timing).
    tx = torch.from_numpy(np.concatenate([obs, act], axis=1))
    exact = model.reward(obs, act)
    rows = []
    for threads in (1, 2):
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
        sess = ort.InferenceSession(onnx, so, providers=["CPUExecutionProvider"])
        feeds = {"obs": obs, "act": act} if ad else {"obs": obs}
        torch.set_num_threads(threads)
        with torch.no_grad():
            t = {
                "r4 exact": best(lambda: model.reward(obs, act, threads=threads), a.repeat),
                "r4 fast": best(lambda: model.reward(obs, act, fast=True, threads=threads), a.repeat),
                "ONNX Runtime": best(lambda: sess.run(None, feeds), a.repeat),
                "PyTorch": best(lambda: net(tx), a.repeat),
            }
        rows.append((threads, t))
        fast = model.reward(obs, act, fast=True, threads=threads)
        ref = sess.run(None, feeds)[0]
    dev_fast = float(np.max(np.abs(fast - exact) / np.maximum(1, np.abs(exact))))
    dev_ort = float(np.max(np.abs(ref - exact) / np.maximum(1, np.abs(exact))))
    # Single calls: one step from Python.
    torch.set_num_threads(1)
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    sess = ort.InferenceSession(onnx, so, providers=["CPUExecutionProvider"])
    o1, a1 = obs[:1], act[:1]
    feeds1 = {"obs": o1, "act": a1} if ad else {"obs": o1}
    n = a.single_calls
    with torch.no_grad():
        single = {
            "r4 exact": per_call(lambda: model.reward(obs[0], act[0]), n, a.repeat),
            "ONNX Runtime": per_call(lambda: sess.run(None, feeds1), n, a.repeat),
            "PyTorch": per_call(lambda: net(tx[:1]), n, a.repeat),
        }
    rust_step = min(r4._r4._reward_loop(model, obs[0], act[0], n) for _ in range(a.repeat)) / n
    shape = f"{od + ad}-" + "-".join(str(h) for h in info["hidden"]) + "-1"
    print(f"{a.rows} rows of a {shape} model, {info['members']} member(s); best of {a.repeat}\n")
    print("| | " + " | ".join(rows[0][1].keys()) + " |")
    print("|---|" + "---|" * len(rows[0][1]))
    for threads, t in rows:
        base = t["r4 exact"]
        cells = [f"{v:.3f} s ({v / base:.2f}×)" for v in t.values()]
        print(f"| {threads} thread{'s' if threads > 1 else ''} | " + " | ".join(cells) + " |")
    print()
    print("| one step from Python | " + " | ".join(single.keys()) + " |")
    print("|---|" + "---|" * len(single))
    print("| per call | " + " | ".join(f"{v * 1e6:.2f} µs" for v in single.values()) + " |")
    print(f"\nthe Rust call inside r4's single step (Model::reward in a loop): {rust_step * 1e6:.3f} µs")
    print(f"\nlargest deviation from r4 exact, relative to max(1, |r|): r4 fast {dev_fast:.1e}, ONNX Runtime {dev_ort:.1e}")


if __name__ == "__main__":
    main()
