"""Shared fixtures: the r4 command and C library built by scripts/python-tests.sh
(or found in the workspace's target folder), and small rated datasets."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _built(env: str, name: str) -> Path:
    if os.environ.get(env):
        p = Path(os.environ[env])
    else:
        target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
        if not target.is_absolute():
            target = ROOT / target
        p = target / "release" / name
    if not p.exists():
        pytest.fail(f"{p} is missing: run scripts/python-tests.sh (it builds it), or set {env}")
    return p


@pytest.fixture(scope="session")
def r4_bin() -> Path:
    return _built("R4_BIN", "r4")


@pytest.fixture(scope="session")
def r4_lib() -> Path:
    return _built("R4_LIB", "libr4.so")


def run(cmd: list, ok=(0,), **kw) -> subprocess.CompletedProcess:
    """Runs a command; its exit status must be one of `ok` (`r4 certify`
    exits 1 for INFEASIBLE)."""
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if p.returncode not in ok:
        raise AssertionError(f"{cmd} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return p


@pytest.fixture(scope="session")
def arm_npz(tmp_path_factory, r4_bin) -> Path:
    """80 rated rollouts of r4's built-in two-link arm, from `r4 gen`."""
    out = tmp_path_factory.mktemp("data") / "arm.npz"
    run([r4_bin, "gen", "--n", "80", "--seed", "3", "--out", out])
    return out


@pytest.fixture(scope="session")
def arm_model(tmp_path_factory, r4_bin, arm_npz) -> Path:
    """A 2-member model trained by `r4 train` on arm_npz."""
    out = tmp_path_factory.mktemp("model") / "arm.r4"
    run([r4_bin, "train", "--data", arm_npz, "--out", out, "--steps", "60",
         "--hidden", "16,16", "--ensemble", "2", "--threads", "1", "--quiet"])
    return out


def synthetic(n: int = 40, h: int = 12, d: int = 5, a: int = 2, classes: int = 3, seed: int = 0,
              ragged: bool = True):
    """Padded rated trajectories whose ratings follow a linear return."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, h, d)).astype(np.float32)
    act = rng.normal(size=(n, h, a)).astype(np.float32)
    lengths = rng.integers(h // 2, h + 1, size=n) if ragged else np.full(n, h)
    w = rng.normal(size=d + a)
    ret = np.array([
        (np.concatenate([obs[i, :lengths[i]], act[i, :lengths[i]]], axis=1) @ w).sum()
        for i in range(n)
    ])
    order = np.argsort(np.argsort(ret))
    ratings = (order * classes // n).astype(np.int64)
    for i in range(n):
        obs[i, lengths[i]:] = 0.0
        act[i, lengths[i]:] = 0.0
    return obs, act, ratings, lengths.astype(np.int64), ret
