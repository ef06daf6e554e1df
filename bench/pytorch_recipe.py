#!/usr/bin/env python3
"""The R4 paper's training recipe in PyTorch, for side-by-side timing with r4.

Recipe: groups of one trajectory per rating class (64 groups a step), predicted
returns = undiscounted sums of a 100-100 ReLU MLP over [s, a] on zero-padded
trajectories (padding masked), soft ranks by PAV with L2 regularisation,
strength 1 (torchsort when installed, else an exact numpy PAV with the same
forward and backward), rMSE loss, Adam 3e-4, 1500 steps.

    python3 bench/pytorch_recipe.py --train ../shared/data/reacher_train.npz \
        --test ../shared/data/reacher_test.npz --threads 1

Prints seconds per step (evaluation excluded) and the test tau-b.
Needs: torch, numpy (scipy optional); torchsort is optional and has no wheel on
PyPI: `pip install --no-build-isolation torchsort` builds it against the
installed torch.
"""
import argparse
import json
import time

import numpy as np
import torch

try:
    import torchsort  # type: ignore

    def soft_rank(x):
        return torchsort.soft_rank(x, regularization="l2", regularization_strength=1.0)

    SOFT_RANK = "torchsort"
except ImportError:  # exact PAV, as google-research fast-soft-sort
    def _pav_desc(y):
        # isotonic regression, non-increasing, of y (1-D numpy); returns solution and block sizes
        n = len(y)
        vals, sizes = [], []
        for v in y:
            vals.append(v)
            sizes.append(1)
            while len(vals) > 1 and vals[-2] <= vals[-1]:
                s = sizes[-2] + sizes[-1]
                vals[-2] = (vals[-2] * sizes[-2] + vals[-1] * sizes[-1]) / s
                sizes[-2] = s
                vals.pop()
                sizes.pop()
        sol = np.repeat(vals, sizes)
        return sol, sizes

    class _SoftRank(torch.autograd.Function):
        @staticmethod
        def forward(ctx, x):
            xs = x.detach().cpu().numpy().astype(np.float64)
            out = np.empty_like(xs)
            saved = []
            for b in range(xs.shape[0]):
                v = xs[b]
                n = len(v)
                perm = np.argsort(-v, kind="stable")
                s = v[perm]
                w = np.arange(n, 0, -1, dtype=np.float64)
                dual, sizes = _pav_desc(s - w)
                primal = s - dual
                r = np.empty(n)
                r[perm] = primal
                out[b] = r
                saved.append((perm, sizes))
            ctx.saved = saved
            return torch.from_numpy(out).to(x.dtype)

        @staticmethod
        def backward(ctx, g):
            gs = g.detach().cpu().numpy().astype(np.float64)
            out = np.empty_like(gs)
            for b, (perm, sizes) in enumerate(ctx.saved):
                gp = gs[b][perm]
                res = np.empty_like(gp)
                start = 0
                for size in sizes:
                    res[start:start + size] = gp[start:start + size].mean()
                    start += size
                v = gp - res
                o = np.empty_like(v)
                o[perm] = v
                out[b] = o
            return torch.from_numpy(out).to(g.dtype)

    def soft_rank(x):
        return _SoftRank.apply(x)

    SOFT_RANK = "numpy PAV (torchsort not installed)"


def kendall_tau_b(x, y):
    try:
        from scipy.stats import kendalltau

        return float(kendalltau(x, y).statistic)
    except ImportError:
        n = len(x)
        c = d = tx = ty = 0
        for i in range(n):
            a = np.sign(x[i] - x[i + 1:])
            b = np.sign(y[i] - y[i + 1:])
            c += int(np.sum(a * b > 0))
            d += int(np.sum(a * b < 0))
            tx += int(np.sum((a == 0) & (b != 0)))
            ty += int(np.sum((b == 0) & (a != 0)))
        return (c - d) / np.sqrt((c + d + tx) * (c + d + ty))


def load(path):
    z = np.load(path)
    x = np.concatenate([z["obs"], z["act"]], axis=-1).astype(np.float32)
    n, h = x.shape[:2]
    mask = (np.arange(h)[None, :] < z["len"][:, None]).astype(np.float32)
    return torch.from_numpy(x), torch.from_numpy(mask), z["rating"].astype(np.int64), z.get("true_return")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--train", required=True)
    ap.add_argument("--test", required=True)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    x, mask, rating, _ = load(a.train)
    xt, maskt, _, true_t = load(a.test)
    k = int(rating.max()) + 1
    by_class = [np.flatnonzero(rating == c) for c in range(k)]
    d = x.shape[-1]
    net = torch.nn.Sequential(
        torch.nn.Linear(d, 100), torch.nn.ReLU(), torch.nn.Linear(100, 100), torch.nn.ReLU(), torch.nn.Linear(100, 1)
    )
    opt = torch.optim.Adam(net.parameters(), lr=3e-4)
    target = torch.arange(1, k + 1, dtype=torch.float32).expand(a.batch, k)
    t_train = 0.0
    for step in range(a.steps):
        t0 = time.perf_counter()
        idx = np.stack([rng.choice(m, size=a.batch) for m in by_class], axis=1)  # [B, k]
        xb = x[idx]  # [B, k, H, d]
        r = net(xb).squeeze(-1) * mask[idx]
        ret = r.sum(-1)
        ranks = soft_rank(ret)
        loss = ((ranks - target) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        t_train += time.perf_counter() - t0
    with torch.no_grad():
        pred = (net(xt).squeeze(-1) * maskt).sum(-1).numpy()
    tau = kendall_tau_b(pred, true_t)
    out = {
        "train": a.train,
        "steps": a.steps,
        "threads": a.threads,
        "soft_rank": SOFT_RANK,
        "seconds_per_step": t_train / a.steps,
        "seconds_total": t_train,
        "test_tau_b": tau,
        "torch": torch.__version__,
    }
    print(json.dumps(out) if a.json else "\n".join(f"{k}: {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
