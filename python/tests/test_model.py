"""r4.Model: the same bits as `r4 relabel` and the C ABI, every layout and
dtype, and bad input refused with the documented exceptions."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

import r4
from conftest import run


@pytest.fixture(scope="module")
def model(arm_model):
    return r4.Model.load(arm_model)


@pytest.fixture(scope="module")
def arrays(arm_npz):
    return r4.Dataset.load(arm_npz).to_arrays()


def test_info_and_bytes(model, arm_model):
    info = model.info
    assert info["members"] == 2 and info["hidden"] == [16, 16]
    assert info["obs_dim"] > 0 and info["gamma"] == 1.0 and not info["state_only"]
    b = model.to_bytes()
    assert b == arm_model.read_bytes()
    again = r4.Model.from_bytes(b)
    o = np.zeros(info["obs_dim"], np.float32)
    a = np.zeros(info["act_dim"], np.float32)
    assert again.reward(o, a) == model.reward(o, a)
    assert "members=2" in repr(model)


def test_same_bits_as_r4_relabel(model, arrays, arm_model, arm_npz, r4_bin, tmp_path):
    out = tmp_path / "rewards.npy"
    run([r4_bin, "relabel", "--model", arm_model, "--data", arm_npz, "--out", out])
    cli = np.load(out)
    mine = model.reward(arrays["obs"], arrays["act"], arrays["lengths"])
    assert mine.dtype == np.float32 and mine.shape == cli.shape
    assert np.array_equal(mine.view(np.uint32), cli.view(np.uint32))
    # Without lengths every step is computed; the valid ones are the same.
    full = model.reward(arrays["obs"], arrays["act"])
    for i, n in enumerate(arrays["lengths"]):
        assert np.array_equal(full[i, :n].view(np.uint32), cli[i, :n].view(np.uint32))


def test_same_bits_as_c_abi(model, arrays, arm_model, r4_lib):
    lib = ctypes.CDLL(str(r4_lib))
    handle = ctypes.c_void_p()
    data = arm_model.read_bytes()
    buf = (ctypes.c_uint8 * len(data)).from_buffer_copy(data)
    assert lib.r4_model_from_bytes(buf, ctypes.c_size_t(len(data)), ctypes.byref(handle)) == 0
    try:
        n = int(arrays["lengths"].sum())
        mask = np.arange(arrays["obs"].shape[1])[None, :] < arrays["lengths"][:, None]
        obs = np.ascontiguousarray(arrays["obs"][mask], np.float32)
        act = np.ascontiguousarray(arrays["act"][mask], np.float32)
        out = np.zeros(n, np.float32)
        fp = ctypes.POINTER(ctypes.c_float)
        lib.r4_reward_batch.argtypes = [ctypes.c_void_p, fp, fp, ctypes.c_size_t, fp]
        st = lib.r4_reward_batch(handle, obs.ctypes.data_as(fp), act.ctypes.data_as(fp), n,
                                 out.ctypes.data_as(fp))
        assert st == 0
        mine = model.reward(obs, act)
        assert np.array_equal(mine.view(np.uint32), out.view(np.uint32))
        # One step through r4_reward.
        one = ctypes.c_float()
        lib.r4_reward.argtypes = [ctypes.c_void_p, fp, ctypes.c_size_t, fp, ctypes.c_size_t, fp]
        st = lib.r4_reward(handle, obs[7].ctypes.data_as(fp), obs.shape[1], act[7].ctypes.data_as(fp),
                           act.shape[1], ctypes.byref(one))
        assert st == 0
        single = model.reward(obs[7], act[7])
        assert isinstance(single, np.float32) and single.shape == ()
        assert np.float32(one.value).view(np.uint32) == single.view(np.uint32)
    finally:
        lib.r4_model_free(handle)


def test_every_layout_and_dtype(model, arrays):
    obs = np.ascontiguousarray(arrays["obs"][:6])
    act = np.ascontiguousarray(arrays["act"][:6])
    want = model.reward(obs, act)
    assert want.shape == obs.shape[:2]
    layouts = {
        "fortran": (np.asfortranarray(obs), np.asfortranarray(act)),
        "float64": (obs.astype(np.float64), act.astype(np.float64)),
        "float64 fortran": (np.asfortranarray(obs.astype(np.float64)), act),
        "strided": (np.repeat(obs, 2, axis=0)[::2], np.repeat(act, 2, axis=0)[::2]),
        "transposed view": (obs.transpose(1, 0, 2).copy().transpose(1, 0, 2), act),
        "lists": (obs.tolist(), act.tolist()),
        "read-only": (obs.copy(), act.copy()),
    }
    layouts["read-only"][0].setflags(write=False)
    for name, (o, a) in layouts.items():
        got = model.reward(o, a)
        assert np.array_equal(got.view(np.uint32), want.view(np.uint32)), name
    # [N, D] rows and single steps agree with [N, H, D].
    rows = model.reward(obs.reshape(-1, obs.shape[2]), act.reshape(-1, act.shape[2]))
    assert np.array_equal(rows.reshape(want.shape), want)
    assert model.reward(obs[2, 3], act[2, 3]) == want[2, 3]
    assert model.reward(obs[2, 3].astype(np.float64), act[2, 3]) == want[2, 3]


def test_float64_conversion_matches_float32(model, arrays):
    o = arrays["obs"][:3].astype(np.float64) + 1e-9  # rounds to the same float32
    assert np.array_equal(model.reward(o, arrays["act"][:3]),
                          model.reward(o.astype(np.float32), arrays["act"][:3]))


def test_ensemble_and_returns(model, arrays):
    obs, act, lengths = arrays["obs"][:5], arrays["act"][:5], arrays["lengths"][:5]
    mean, std = model.reward_ensemble(obs, act)
    assert mean.shape == obs.shape[:2] and std.shape == obs.shape[:2]
    assert np.all(std >= 0) and np.any(std > 0)
    assert np.array_equal(mean, model.reward(obs, act))
    # The std is the population std of the members' rewards (members
    # recomputed in float64 from the model's weights and activations).
    w = model.weights()
    assert model.info["activation"] == "relu"
    out = {"linear": lambda z: z, "tanh": np.tanh,
           "softplus": lambda z: np.where(z > 20, z, np.log1p(np.exp(np.minimum(z, 20))))}[
        model.info["output_activation"]]
    x = (np.concatenate([obs, act], axis=-1).astype(np.float64) - w["mean"]) * w["inv_std"]
    per = []
    for layers in w["members"]:
        h = x
        for i, (W, b) in enumerate(layers):
            h = h @ W.astype(np.float64) + b
            if i + 1 < len(layers):
                h = np.maximum(h, 0.0)
        per.append(w["output_scale"] * out(h[..., 0]) + w["output_shift"])
    per = np.stack(per, axis=-1)
    np.testing.assert_allclose(per.mean(axis=-1), mean, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(per.std(axis=-1), std, rtol=1e-4, atol=1e-5)
    m1, s1 = model.reward_ensemble(obs[0, 0], act[0, 0])
    assert m1 == mean[0, 0] and s1 == std[0, 0]
    g = model.returns(obs, act, lengths)
    assert g.dtype == np.float64 and g.shape == (5,)
    r = model.reward(obs, act, lengths).astype(np.float64)
    np.testing.assert_allclose(g, r.sum(axis=1), rtol=1e-6)
    one = model.returns(obs[1, : lengths[1]], act[1, : lengths[1]])
    assert one == g[1]


def test_large_batch_releases_the_gil_and_matches(model):
    # Above the parallel threshold: chunked over threads, the same bits.
    rng = np.random.default_rng(1)
    d, a = model.info["obs_dim"], model.info["act_dim"]
    obs = rng.normal(size=(150_000, d)).astype(np.float32)
    act = rng.normal(size=(150_000, a)).astype(np.float32)
    big = model.reward(obs, act)
    parts = np.concatenate([model.reward(obs[i:i + 1000], act[i:i + 1000]) for i in range(0, 150_000, 1000)])
    assert np.array_equal(big, parts)
    # Conversions of large float64 and strided inputs are split over threads too.
    for o, a in [(obs.astype(np.float64), act.astype(np.float64)),
                 (np.asfortranarray(obs), act),
                 (np.repeat(obs, 2, axis=0)[::2], np.asfortranarray(act.astype(np.float64)))]:
        assert o.size > 1 << 20 or a.size <= 1 << 20
        assert np.array_equal(model.reward(o, a), big)


def test_threads_and_the_fast_path(model):
    rng = np.random.default_rng(2)
    d, a = model.info["obs_dim"], model.info["act_dim"]
    obs = rng.normal(size=(40_000, d)).astype(np.float32)
    act = rng.normal(size=(40_000, a)).astype(np.float32)
    exact = model.reward(obs, act)
    for t in (1, 2, 3):
        assert np.array_equal(model.reward(obs, act, threads=t), exact)
    fast = model.reward(obs, act, fast=True)
    # Fused multiply-adds: not bit-identical, within the documented bound.
    assert np.max(np.abs(fast - exact) / np.maximum(1.0, np.abs(exact))) <= 1e-5
    assert np.array_equal(model.reward(obs, act, fast=True, threads=1), fast)
    assert np.array_equal(model.reward(obs, act, threads=0), exact)
    assert np.array_equal(model.reward(obs, act, threads=np.int64(2)), exact)
    for bad in (-1, 2 ** 70, 1.5, True, "2"):
        with pytest.raises(r4.ConfigError, match="threads"):
            model.reward(obs, act, threads=bad)


@pytest.mark.parametrize("case", [
    "nan obs", "inf act", "wrong obs dim", "wrong act dim", "int dtype", "object array",
    "4-d", "act missing", "act rows differ", "ragged list", "bool dtype", "string",
])
def test_bad_input_raises_data_error(model, arrays, case):
    obs = arrays["obs"][:3].copy()
    act = arrays["act"][:3].copy()
    if case == "nan obs":
        obs[1, 2, 0] = np.nan
        args = (obs, act)
    elif case == "inf act":
        act[0, 1, 1] = np.inf
        args = (obs, act)
    elif case == "wrong obs dim":
        args = (obs[..., :-1], act)
    elif case == "wrong act dim":
        args = (obs, act[..., :-1])
    elif case == "int dtype":
        args = (obs.astype(np.int64), act)
    elif case == "object array":
        args = (obs.astype(object), act)
    elif case == "4-d":
        args = (obs[None], act[None])
    elif case == "act missing":
        args = (obs, None)
    elif case == "act rows differ":
        args = (obs, act[:2])
    elif case == "ragged list":
        args = ([[0.0] * obs.shape[2], [0.0]], None)
    elif case == "bool dtype":
        args = (obs > 0, act)
    else:
        args = ("abc", act)
    before = (obs.copy(), act.copy())
    with pytest.raises(r4.DataError) as e:
        model.reward(*args)
    assert isinstance(e.value, ValueError) and isinstance(e.value, r4.Error)
    assert str(e.value)
    # The caller's arrays are untouched.
    assert np.array_equal(obs, before[0], equal_nan=True)
    assert np.array_equal(act, before[1], equal_nan=True)
    if case == "nan obs":
        assert "obs[1, 2, 0]" in str(e.value)


def test_lengths_checked(model, arrays):
    obs, act = arrays["obs"][:3], arrays["act"][:3]
    h = obs.shape[1]
    for bad in ([1, 2, h + 1], [0, 1, 1], [1, 2], [1.0, 2.0, 3.0]):
        with pytest.raises(r4.DataError):
            model.reward(obs, act, np.asarray(bad))
        with pytest.raises(r4.DataError):
            model.returns(obs, act, np.asarray(bad))
    # Padding past the lengths is never read: NaN there is fine.
    o = obs.copy()
    o[0, 1:] = np.nan
    r = model.reward(o, act, [1, h, h])
    assert np.all(r[0, 1:] == 0) and np.all(np.isfinite(r))
    assert np.isfinite(model.returns(o, act, [1, h, h])).all()


def test_bad_model_bytes(arm_model, tmp_path):
    b = bytearray(arm_model.read_bytes())
    b[len(b) // 2] ^= 0xFF
    with pytest.raises(r4.ModelError):
        r4.Model.from_bytes(bytes(b))
    with pytest.raises(r4.ModelError):
        r4.Model.from_bytes(b"R4RM")
    with pytest.raises(r4.MissingFileError) as e:
        r4.Model.load(tmp_path / "missing.r4")
    # ... which is also Python's FileNotFoundError, and an r4.Error.
    assert isinstance(e.value, FileNotFoundError) and isinstance(e.value, r4.Error)
    assert e.value.errno == 2 and "missing.r4" in str(e.value)
    bad = tmp_path / "bad.r4"
    bad.write_bytes(b"not a model")
    with pytest.raises(r4.ModelError):
        r4.Model.load(bad)


def test_save_roundtrip(model, tmp_path):
    p = tmp_path / "m.r4"
    model.save(p)
    assert r4.Model.load(p).to_bytes() == model.to_bytes()
    with pytest.raises(r4.FileError) as e:
        model.save(tmp_path / "no" / "such" / "dir" / "m.r4")
    assert isinstance(e.value, OSError) and isinstance(e.value, r4.Error)


def test_pickle_copy_and_equality(model, arrays, arm_model):
    import copy
    import pickle

    obs, act = arrays["obs"][:3], arrays["act"][:3]
    for other in (pickle.loads(pickle.dumps(model)), copy.copy(model), copy.deepcopy(model)):
        assert isinstance(other, r4.Model)
        assert other == model and hash(other) == hash(model)
        np.testing.assert_array_equal(other.reward(obs, act), model.reward(obs, act))
    assert model == r4.Model.load(arm_model)
    other = r4.train(_tiny(), steps=5, hidden=[4], ensemble=1, l2=0, progress=False).model
    assert model != other and model != "a model"


def _tiny():
    rng = np.random.default_rng(1)
    obs = [rng.normal(size=(4, 10)).astype(np.float32) for _ in range(6)]
    act = [rng.normal(size=(4, 2)).astype(np.float32) for _ in range(6)]
    return r4.from_trajectories(obs, act, [0, 0, 1, 1, 2, 2])
