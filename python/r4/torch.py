"""A model as a PyTorch ``nn.Module``: the same architecture, input
normalisation, hidden and output activations, output scale and shift, and
ensemble, so research that differentiates through the reward (shaping, IRL,
model-based RL) or fine-tunes it can start from an r4 model. torch is an
optional dependency: ``pip install torch``.

The module's rewards agree with ``model.reward`` to float32 rounding (the
order of the sums differs; r4's own paths are the bit-exact ones).

>>> import numpy as np, r4                                           # doctest: +SKIP
>>> from r4.torch import RewardNet                                   # doctest: +SKIP
>>> net = RewardNet(r4.Model.load("reward.r4"))                      # doctest: +SKIP
>>> r = net(torch.as_tensor(obs), torch.as_tensor(act))              # doctest: +SKIP
"""

from __future__ import annotations

from typing import Any, List, Optional

import numpy as np

try:
    import torch
    from torch import nn
except ImportError as e:  # pragma: no cover - exercised without torch
    raise ImportError("r4.torch needs PyTorch: pip install torch") from e

from . import _r4

__all__ = ["RewardNet"]

#: r4-core's leaky-ReLU slope and the input above which softplus is the identity.
LEAKY_SLOPE = 0.01
SOFTPLUS_LINEAR_ABOVE = 20.0


class RewardNet(nn.Module):
    """``model`` (an ``r4.Model``) as an ``nn.Module``.

    ``forward(obs, act=None)`` takes ``obs [..., obs_dim]`` and ``act
    [..., act_dim]`` (ignored, and optional, for a state-only model) and gives
    the reward ``[...]``: ``output_shift + mean_k(output_scale * τ(f_k(x)))``
    with ``x = ([s, a] - mean) * inv_std``, ``f_k`` member ``k``'s layers with
    the model's hidden activation between them and ``τ`` its output
    activation. ``members(obs, act)`` gives every member's reward ``[..., K]``
    (shift included), whose population std is ``model.reward_ensemble``'s.

    The normalisation, scale and shift are buffers (moved by ``.to()``, not
    trained); the layers are parameters (``requires_grad`` as torch sets it),
    so the reward can be fine-tuned or differentiated through.
    """

    def __init__(self, model: "_r4.Model", dtype: Any = None) -> None:
        super().__init__()
        info = model.info
        w = model.weights()
        dtype = dtype or torch.float32
        self.obs_dim = int(info["obs_dim"])
        self.act_dim = 0 if info["state_only"] else int(info["act_dim"])
        self.state_only = bool(info["state_only"])
        hidden = info["activation"]
        if hidden == "relu":
            self._hidden_act = nn.ReLU()
        elif hidden == "leaky-relu":
            self._hidden_act = nn.LeakyReLU(LEAKY_SLOPE)
        else:  # pragma: no cover - a newer model file
            raise _r4.ModelError(f"r4.torch: no PyTorch form of the hidden activation {hidden!r}")
        self.output_activation = info["output_activation"]
        if self.output_activation not in ("linear", "tanh", "softplus"):  # pragma: no cover
            raise _r4.ModelError(f"r4.torch: no PyTorch form of the output {self.output_activation!r}")
        t = lambda a: torch.as_tensor(np.asarray(a), dtype=dtype)  # noqa: E731
        self.register_buffer("mean", t(w["mean"]))
        self.register_buffer("inv_std", t(w["inv_std"]))
        self.register_buffer("output_scale", t(np.float32(w["output_scale"])))
        self.register_buffer("output_shift", t(np.float32(w["output_shift"])))
        self.nets = nn.ModuleList()
        for layers in w["members"]:
            seq: List[nn.Module] = []
            for i, (weight, bias) in enumerate(layers):
                lin = nn.Linear(weight.shape[0], weight.shape[1], dtype=dtype)
                with torch.no_grad():
                    lin.weight.copy_(t(weight).T)
                    lin.bias.copy_(t(bias))
                seq.append(lin)
                if i + 1 < len(layers):
                    seq.append(self._hidden_act)
            self.nets.append(nn.Sequential(*seq))

    def _inputs(self, obs: "torch.Tensor", act: Optional["torch.Tensor"]) -> "torch.Tensor":
        if obs.shape[-1] != self.obs_dim:
            raise _r4.DataError(f"obs has {obs.shape[-1]} values per step; the model reads {self.obs_dim}")
        if self.state_only:
            x = obs
        else:
            if act is None:
                raise _r4.DataError(f"the model reads {self.act_dim} action values per step; act is None")
            if act.shape[-1] != self.act_dim or act.shape[:-1] != obs.shape[:-1]:
                raise _r4.DataError(
                    f"act has shape {tuple(act.shape)}; expected {tuple(obs.shape[:-1]) + (self.act_dim,)}"
                )
            x = torch.cat([obs, act.to(obs.dtype)], dim=-1)
        return (x - self.mean) * self.inv_std

    def _out(self, z: "torch.Tensor") -> "torch.Tensor":
        if self.output_activation == "tanh":
            z = torch.tanh(z)
        elif self.output_activation == "softplus":
            z = nn.functional.softplus(z, beta=1.0, threshold=SOFTPLUS_LINEAR_ABOVE)
        return self.output_scale * z

    def members(self, obs: "torch.Tensor", act: Optional["torch.Tensor"] = None) -> "torch.Tensor":
        """Every member's reward, shift included: ``[..., K]``."""
        x = self._inputs(obs, act)
        outs = [self._out(net(x)).squeeze(-1) for net in self.nets]
        return torch.stack(outs, dim=-1) + self.output_shift

    def forward(self, obs: "torch.Tensor", act: Optional["torch.Tensor"] = None) -> "torch.Tensor":
        x = self._inputs(obs, act)
        outs = [self._out(net(x)).squeeze(-1) for net in self.nets]
        return torch.stack(outs, dim=-1).mean(dim=-1) + self.output_shift
