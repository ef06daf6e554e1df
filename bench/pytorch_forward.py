#!/usr/bin/env python3
"""PyTorch's batched CPU forward of the 12-100-100-1 reward MLP, for comparison
with `r4_reward_batch` (cargo bench -p r4-ffi --bench ffi).

    python3 bench/pytorch_forward.py --rows 1000000 --threads 1
"""
import argparse
import statistics
import time

import torch

ap = argparse.ArgumentParser()
ap.add_argument("--rows", type=int, default=1_000_000)
ap.add_argument("--threads", type=int, default=1)
ap.add_argument("--repeats", type=int, default=7)
a = ap.parse_args()
torch.set_num_threads(a.threads)
net = torch.nn.Sequential(
    torch.nn.Linear(12, 100), torch.nn.ReLU(), torch.nn.Linear(100, 100), torch.nn.ReLU(), torch.nn.Linear(100, 1)
)
x = torch.randn(a.rows, 12)
single = torch.randn(1, 12)
times = []
with torch.inference_mode():
    net(x[:1000])
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        net(x)
        times.append(time.perf_counter() - t0)
    one = []
    for _ in range(2000):
        t0 = time.perf_counter()
        net(single)
        one.append(time.perf_counter() - t0)
print(f"torch {torch.__version__}, {a.threads} thread(s)")
print(f"batched forward of {a.rows} rows: median {statistics.median(times):.4f} s")
print(f"single-sample forward: median {statistics.median(one) * 1e6:.2f} us")
