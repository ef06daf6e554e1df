#!/usr/bin/env python3
"""r4's Python package against PyTorch on the same network, in one process:

* `model.reward` on 1M rows `[N, D]` (float32, C order) against the same
  ensemble as a PyTorch module (weights from `model.weights()`), both with
  all cores and with one thread;
* the per-call overhead of a single-step `model.reward(obs, act)`: the Python
  call's time minus the Rust call's (`r4._r4._reward_loop`, the same
  `Model::reward` in a Rust loop).

    python bench/python_reward.py --model reward.r4      # or a fresh random model
    python bench/python_reward.py --obs 11 --act 3 --hidden 100,100 --members 1

Needs numpy and torch (python/requirements-test.txt installs both).
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import numpy as np
import torch

import r4


def random_model(obs: int, act: int, hidden: list, members: int) -> r4.Model:
    """An r4 model of the given shape, trained for a few steps on random data."""
    rng = np.random.default_rng(0)
    n, h = 40, 10
    o = rng.normal(size=(n, h, obs)).astype(np.float32)
    a = rng.normal(size=(n, h, act)).astype(np.float32)
    ratings = np.arange(n) % 4
    ds = r4.Dataset(o, a, ratings)
    return r4.train(ds, steps=5, hidden=hidden, ensemble=members, progress=False).model


def torch_module(model: r4.Model) -> torch.nn.Module:
    w = model.weights()
    nets = []
    for layers in w["members"]:
        mods = []
        for i, (W, b) in enumerate(layers):
            lin = torch.nn.Linear(W.shape[0], W.shape[1])
            with torch.no_grad():
                lin.weight.copy_(torch.from_numpy(np.ascontiguousarray(W.T)))
                lin.bias.copy_(torch.from_numpy(b))
            mods.append(lin)
            if i + 1 < len(layers):
                mods.append(torch.nn.ReLU())
        nets.append(torch.nn.Sequential(*mods))
    mean = torch.from_numpy(w["mean"])
    inv = torch.from_numpy(w["inv_std"])
    scale, shift = w["output_scale"], w["output_shift"]

    class Ensemble(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.nets = torch.nn.ModuleList(nets)

        def forward(self, x):
            z = (x - mean) * inv
            out = sum(n(z) for n in self.nets) / len(self.nets)
            return (out * scale + shift).squeeze(-1)

    return Ensemble()


def best(f, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model")
    ap.add_argument("--obs", type=int, default=11)
    ap.add_argument("--act", type=int, default=3)
    ap.add_argument("--hidden", default="100,100")
    ap.add_argument("--members", type=int, default=1)
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--calls", type=int, default=200_000)
    a = ap.parse_args()
    model = r4.Model.load(a.model) if a.model else random_model(
        a.obs, a.act, [int(x) for x in a.hidden.split(",")], a.members)
    info = model.info
    d, k = info["obs_dim"], info["act_dim"]
    print(f"model: obs {d}, act {k}, hidden {info['hidden']}, members {info['members']}; "
          f"{os.cpu_count()} cores")
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(a.rows, d)).astype(np.float32)
    act = rng.normal(size=(a.rows, k)).astype(np.float32)
    net = torch_module(model)
    x = torch.from_numpy(np.concatenate([obs, act], axis=1))
    with torch.inference_mode():
        ref = net(x[:1000]).numpy()
    got = model.reward(obs[:1000], act[:1000])
    print(f"max |r4 - torch| on 1000 rows: {np.abs(ref - got).max():.2e}")

    print(f"\nbatch of {a.rows} rows (best / median of {a.repeats}):")
    for threads in (os.cpu_count(), 1):
        torch.set_num_threads(threads)
        with torch.inference_mode():
            tb, tm = best(lambda: net(x), a.repeats)
        print(f"  torch, {threads} thread(s): {tb * 1e3:8.1f} / {tm * 1e3:8.1f} ms")
    rb, rm = best(lambda: model.reward(obs, act), a.repeats)
    print(f"  r4 model.reward (all cores): {rb * 1e3:8.1f} / {rm * 1e3:8.1f} ms  "
          f"({tb / rb:.2f}x torch 1 thread)")
    o64c, a64c = obs.astype(np.float64), act.astype(np.float64)
    fb, fm = best(lambda: model.reward(o64c, a64c), a.repeats)
    print(f"  r4 model.reward, float64 C-contiguous (converted once): "
          f"{fb * 1e3:8.1f} / {fm * 1e3:8.1f} ms")
    xd = np.concatenate([obs, act], axis=1).astype(np.float64)
    o64, a64 = xd[:, :d], xd[:, d:]
    cb, cm = best(lambda: model.reward(o64, a64), a.repeats)
    print(f"  r4 model.reward, float64 non-contiguous views (copied once): "
          f"{cb * 1e3:8.1f} / {cm * 1e3:8.1f} ms")

    o1, a1 = obs[0].copy(), act[0].copy()
    n = a.calls
    model.reward(o1, a1)
    py_t = min(best(lambda: [model.reward(o1, a1) for _ in range(n)], 3)) / n
    rust_t = min(r4._r4._reward_loop(model, o1, a1, n) for _ in range(3)) / n
    print(f"\nsingle step ({n} calls): Python model.reward {py_t * 1e6:.2f} us, "
          f"Rust Model::reward {rust_t * 1e6:.2f} us, overhead {(py_t - rust_t) * 1e6:.2f} us")
    with torch.inference_mode():
        t1 = x[:1]
        torch.set_num_threads(1)
        tt = min(best(lambda: [net(t1) for _ in range(n // 10)], 3)) / (n // 10)
    print(f"  (torch, one row per call: {tt * 1e6:.2f} us)")


if __name__ == "__main__":
    main()
