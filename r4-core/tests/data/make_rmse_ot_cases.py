# Reference soft ranks and VJPs of IRLL/R4 src/lossFunctions/rMSE_ot.py
# (normalize + utils.Rank_Sort, minus 1), run by their own code in float64.
import json, sys
import numpy as np, torch
from irll_utils import Rank_Sort
torch.set_default_dtype(torch.float64)

def normalize(x):  # rMSE_ot.py
    return (x - x.mean()) / (x.std() + 1e-8)

cases = []
rng = np.random.default_rng(3)
inputs = [[0.3, -1.2, 2.5, 0.9]] + [list(rng.normal(size=n) * s) for n, s in [(5, 1.0), (8, 3.0), (16, 0.2), (33, 10.0)]]
for eps in [0.1, 0.3, 1.0]:
    for x in inputs:
        n = len(x)
        xt = torch.tensor(x, requires_grad=True)
        a = torch.ones(n) / n
        b = torch.ones(n) / n
        y = torch.linspace(0, 1, n)
        R, _ = Rank_Sort(a, b, normalize(xt), y, eps, 2, 1e-13)
        R = R - 1
        g = rng.normal(size=n)
        (R * torch.tensor(g)).sum().backward()
        cases.append({"op": "sinkhorn_zscore", "eps": eps, "x": [float(v) for v in x], "ranks": R.detach().tolist(),
                      "g": g.tolist(), "vjp": xt.grad.tolist()})
json.dump({"about": "IRLL/R4 rMSE_ot.py soft ranks (normalize, Rank_Sort - 1) and their VJPs by torch autograd, float64, nu=1e-13", "cases": cases}, open(sys.argv[1], "w"), indent=0)
print(cases[0]["ranks"], len(cases))
