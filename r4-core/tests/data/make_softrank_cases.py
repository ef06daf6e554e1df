# Recomputes every soft rank and VJP of softrank_cases.json with the
# reference implementations themselves and reports how far each (op, eps)
# is from the committed numbers; with --write, writes the recomputed file.
#
#   pav_l2, pav_kl: google-research/fast-soft-sort numpy_ops.SoftRank(x,
#                   direction="ASCENDING", regularization_strength=eps,
#                   regularization="l2"|"kl").compute() - 1 and .vjp(g)
#   sinkhorn:       ott-jax ott.tools.soft_sort.ranks(x, epsilon=eps,
#                   threshold=1e-12, max_iterations=1_000_000) in float64
#                   (jax_enable_x64), VJP by jax.vjp
#
# The inputs (op, eps, x, g) are the committed file's. Checked with
# fast-soft-sort commit 6a52ce79869ab16e1e0f39149a84f50f8ad648c5, ott-jax 0.6.0,
# jax 0.10.2, numpy 2.4.6 (see README.md for the agreement it found).
#
#   pip install ott-jax numpy          # and a checkout of fast-soft-sort
#   python make_softrank_cases.py --fss fast-soft-sort softrank_cases.json [--write out.json]
import argparse, json, sys, warnings

import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("--fss", required=True, help="google-research/fast-soft-sort checkout")
ap.add_argument("cases", help="the committed softrank_cases.json (inputs, and numbers to compare)")
ap.add_argument("--write", help="write the recomputed cases here")
ap.add_argument("--threshold", type=float, default=1e-12, help="ott-jax Sinkhorn threshold")
ap.add_argument("--only", help="recompute only these cases, e.g. pav_l2,sinkhorn:0.1 (op, or op:eps)")
args = ap.parse_args()
sys.path.insert(0, args.fss)
warnings.filterwarnings("ignore", message="Numba could not be imported")
from fast_soft_sort import numpy_ops  # noqa: E402
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
from ott.tools import soft_sort  # noqa: E402

data = json.load(open(args.cases))
worst, failed, out = {}, [], []
only = [tuple(o.split(":")) for o in args.only.split(",")] if args.only else None


def chosen(c):
    return only is None or any(o[0] == c["op"] and (len(o) == 1 or float(o[1]) == c["eps"]) for o in only)


for c in data["cases"]:
    if not chosen(c):
        out.append(c)
        continue
    x, g = np.array(c["x"]), np.array(c["g"])
    if c["op"] in ("pav_l2", "pav_kl"):
        op = numpy_ops.SoftRank(x, direction="ASCENDING", regularization_strength=c["eps"],
                                regularization=c["op"][4:])
        ranks, vjp = op.compute() - 1, op.vjp(g)
    elif c["op"] == "sinkhorn":
        f = lambda z: soft_sort.ranks(z, epsilon=c["eps"], threshold=args.threshold,
                                      max_iterations=1_000_000)
        try:
            r, pull = jax.vjp(f, jnp.array(x))
            (v,) = pull(jnp.array(g))
            ranks, vjp = np.array(r), np.array(v)
            if not (np.isfinite(ranks).all() and np.isfinite(vjp).all()):
                raise FloatingPointError("non-finite")
        except Exception as e:  # ott-jax's implicit differentiation can fail (NaN)
            failed.append((c["op"], c["eps"], len(x), type(e).__name__))
            out.append(c)
            continue
    else:
        sys.exit(f"unknown op {c['op']}")
    key = (c["op"], c["eps"])
    er = float(np.max(np.abs(ranks - c["ranks"]), initial=0.0))
    ev = float(np.max(np.abs(vjp - c["vjp"]), initial=0.0))
    w = worst.get(key, (0.0, 0.0, 0))
    worst[key] = (max(w[0], er), max(w[1], ev), w[2] + 1)
    out.append({**c, "ranks": ranks.tolist(), "vjp": vjp.tolist()})

print("op        eps     cases  worst |rank diff|  worst |vjp diff|")
for (op, eps), (er, ev, n) in sorted(worst.items()):
    print(f"{op:9} {eps:<7} {n:5}  {er:17.2e}  {ev:16.2e}")
for f in failed:
    print("not recomputed (kept as committed):", *f)
if args.write:
    json.dump({**data, "cases": out}, open(args.write, "w"), indent=0)
