"""r4.torch.RewardNet: the model as an nn.Module, agreeing with model.reward
to float32 rounding for every hidden and output activation, state-only
models and ensembles, with gradients through it."""

from __future__ import annotations

import numpy as np
import pytest

import r4

torch = pytest.importorskip("torch")
from r4.torch import RewardNet  # noqa: E402


def _data(state_only=False, seed=0):
    rng = np.random.default_rng(seed)
    obs = [rng.normal(size=(int(rng.integers(3, 9)), 5)).astype(np.float32) for _ in range(24)]
    act = None if state_only else [rng.normal(size=(len(o), 2)).astype(np.float32) for o in obs]
    ret = [float(o.sum()) for o in obs]
    ratings = np.searchsorted(np.quantile(ret, [1 / 3, 2 / 3]), ret)
    return r4.from_trajectories(obs, act, ratings), rng


@pytest.mark.parametrize("opts", [
    {"hidden": [16, 8], "ensemble": 3},
    {"hidden": [8], "activation": "leaky-relu", "output_activation": "tanh", "ensemble": 2},
    {"hidden": [8, 8], "output_activation": "softplus", "ensemble": 1},
    {"linear": True, "ensemble": 2},
    {"hidden": [8], "state_only": True, "ensemble": 2},
], ids=["relu-linear", "leaky-tanh", "softplus", "linear", "state-only"])
def test_reward_net_agrees_with_the_model(opts):
    ds, rng = _data(state_only=opts.get("state_only", False))
    model = r4.train(ds, steps=40, l2=0.01, progress=False, **opts).model
    net = RewardNet(model)
    obs = rng.normal(size=(200, 5)).astype(np.float32)
    act = None if opts.get("state_only") else rng.normal(size=(200, 2)).astype(np.float32)
    want = model.reward(obs, act)
    with torch.no_grad():
        got = net(torch.as_tensor(obs), None if act is None else torch.as_tensor(act)).numpy()
    assert got.shape == want.shape and got.dtype == np.float32
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5 * max(1.0, float(np.abs(want).max())))
    # Members: their population std is the ensemble's.
    mean, std = model.reward_ensemble(obs, act)
    with torch.no_grad():
        per = net.members(torch.as_tensor(obs), None if act is None else torch.as_tensor(act)).numpy()
    assert per.shape == (200, model.info["members"])
    np.testing.assert_allclose(per.std(axis=-1), std, rtol=1e-4, atol=1e-5)
    # Batched leading axes, and a gradient with respect to the observation.
    o = torch.as_tensor(obs[:6].reshape(2, 3, 5)).requires_grad_(True)
    a = None if act is None else torch.as_tensor(act[:6].reshape(2, 3, 2))
    r = net(o, a)
    assert r.shape == (2, 3)
    r.sum().backward()
    assert o.grad is not None and torch.isfinite(o.grad).all()


def test_reward_net_refuses_inputs_of_other_sizes():
    ds, _ = _data()
    net = RewardNet(r4.train(ds, steps=5, hidden=[4], ensemble=1, l2=0, progress=False).model)
    with pytest.raises(r4.DataError, match="obs has 4"):
        net(torch.zeros(3, 4), torch.zeros(3, 2))
    with pytest.raises(r4.DataError, match="act is None"):
        net(torch.zeros(3, 5))
    with pytest.raises(r4.DataError, match="act has shape"):
        net(torch.zeros(3, 5), torch.zeros(3, 3))
    # Fine-tuning: the layers are parameters, the normalisation is not.
    names = {n for n, _ in net.named_parameters()}
    assert names and all(n.startswith("nets.") for n in names)
    assert {"mean", "inv_std", "output_scale", "output_shift"} <= {n for n, _ in net.named_buffers()}
