# The rMSE loss value and its gradient, computed by the R4 authors' own loss
# functions (IRLL/R4 src/lossFunctions, commit recorded below):
#
#   rmse_ot:  rMSE_ot.ranking_mse_ot(pred, classes, eps, power=2, nu)
#             (z-score, utils.Rank_Sort - 1, mse_loss against the classes)
#   rmse_pav: ranking_mse.ranking_mse(pred, classes, regularization_strength=eps)
#             (fast-soft-sort soft_rank of both, mse_loss; the targets stored
#             are their soft ranks of the classes, minus 1)
#
# Gradients by torch autograd, in float64. ranking_mse_ot casts its inputs
# with Tensor.float() (float32), where their Sinkhorn loop cannot reach a tight
# threshold; here .float() is the identity so that the case is float64, and
# nu is tightened from their 1e-5 to 1e-13.
#
#   python make_rmse_loss_cases.py --authors IRLL-R4/src --fss fast-soft-sort out.json
#
# needs numpy and torch; --authors is a checkout of IRLL/R4's src folder and
# --fss one of google-research/fast-soft-sort.
import argparse, json, subprocess, sys

import numpy as np
import torch

ap = argparse.ArgumentParser()
ap.add_argument("--authors", required=True, help="IRLL/R4 src/ folder")
ap.add_argument("--fss", required=True, help="google-research/fast-soft-sort checkout")
ap.add_argument("--authors-commit", help="their commit, when --authors is not a git checkout")
ap.add_argument("--fss-commit", help="its commit, when --fss is not a git checkout")
ap.add_argument("out")
args = ap.parse_args()
sys.path.insert(0, args.fss)
sys.path.insert(0, args.authors)
torch.set_default_dtype(torch.float64)
torch.Tensor.float = lambda self: self  # keep float64 (see above)
from lossFunctions.rMSE_ot import ranking_mse_ot  # noqa: E402
from lossFunctions.ranking_mse import ranking_mse  # noqa: E402
from fast_soft_sort.pytorch_ops import soft_rank  # noqa: E402


def commit(path):
    try:
        return subprocess.run(["git", "-C", path, "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"


rng = np.random.default_rng(11)
groups = []
for n, k in [(4, 4), (5, 3), (8, 4), (12, 3), (16, 8), (33, 5)]:
    for scale in [0.3, 1.0, 5.0]:
        classes = np.sort(rng.integers(0, k, size=n)).astype(float)
        classes[: k] = np.arange(k)  # every class present at least once
        rng.shuffle(classes)
        pred = rng.normal(size=n) * scale + 0.4 * scale * classes
        groups.append((pred, classes))

cases = []
for eps in [0.1, 0.3, 1.0]:
    for pred, classes in groups:
        x = torch.tensor(pred, requires_grad=True)
        loss = ranking_mse_ot(x, torch.tensor(classes), eps=eps, power=2, nu=1e-13)
        loss.backward()
        cases.append({"op": "rmse_ot", "eps": eps, "x": pred.tolist(), "targets": classes.tolist(),
                      "loss": loss.item(), "grad": x.grad.tolist()})
for eps in [0.1, 1.0, 10.0]:
    for pred, classes in groups:
        x = torch.tensor(pred[:, None], requires_grad=True)
        gt = torch.tensor(classes[:, None])
        loss = ranking_mse(x, gt, regularization_strength=eps)
        loss.backward()
        targets = soft_rank(gt.T, regularization_strength=eps)[0] - 1
        cases.append({"op": "rmse_pav", "eps": eps, "x": pred.tolist(), "targets": targets.tolist(),
                      "loss": loss.item(), "grad": x.grad[:, 0].tolist()})
about = ("IRLL/R4 rMSE loss values and gradients (rMSE_ot.ranking_mse_ot, ranking_mse.ranking_mse) by "
         f"torch {torch.__version__} autograd, float64; IRLL/R4 commit {args.authors_commit or commit(args.authors)}, "
         f"fast-soft-sort commit {args.fss_commit or commit(args.fss)}")
json.dump({"about": about, "cases": cases}, open(args.out, "w"), indent=0)
print(about, len(cases))
