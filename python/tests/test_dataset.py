"""r4.Dataset: arrays and files, as the CLI reads them; bad input refused."""

from __future__ import annotations

import numpy as np
import pytest

import r4
from conftest import synthetic


def test_from_arrays_roundtrip(tmp_path):
    obs, act, ratings, lengths, ret = synthetic(seed=0)
    ds = r4.Dataset(obs, act, ratings, lengths, ret)
    assert len(ds) == 40 and ds.obs_dim == 5 and ds.act_dim == 2 and ds.num_classes == 3
    assert ds.horizon == 12 and ds.total_steps == lengths.sum()
    assert list(ds.lengths) == list(lengths) and list(ds.ratings) == list(ratings)
    np.testing.assert_array_equal(ds.true_return, ret)
    a = ds.to_arrays()
    np.testing.assert_array_equal(a["obs"], obs)
    np.testing.assert_array_equal(a["act"], act)
    p = tmp_path / "d.npz"
    ds.save(p)
    back = r4.Dataset.load(p)
    b = back.to_arrays()
    for k in ("obs", "act", "ratings", "lengths", "true_return"):
        np.testing.assert_array_equal(a[k], b[k])
    assert "40 trajectories" in repr(ds)
    pick = [int(np.flatnonzero(ratings == c)[0]) for c in (2, 0, 1)]
    sub = ds.subset(pick)
    assert len(sub) == 3 and list(sub.ratings) == [2, 0, 1]
    with pytest.raises(r4.DataError, match="class"):
        ds.subset(pick[:2])  # a class without trajectories
    with pytest.raises(r4.DataError):
        ds.subset([len(ds)])


def test_dtypes_and_layouts_accepted():
    obs, act, ratings, lengths, _ = synthetic(seed=1)
    base = r4.Dataset(obs, act, ratings, lengths).to_arrays()
    for o, a, r, l in [
        (obs.astype(np.float64), act.astype(np.float64), ratings.astype(np.int32), lengths.astype(np.uint16)),
        (np.asfortranarray(obs), np.asfortranarray(act), list(ratings), list(lengths)),
    ]:
        got = r4.Dataset(o, a, r, l).to_arrays()
        np.testing.assert_array_equal(got["obs"], base["obs"])
        np.testing.assert_array_equal(got["act"], base["act"])


def test_integer_observations_and_rating_scales_as_the_loaders_take_them(tmp_path):
    obs, act, ratings, lengths, _ = synthetic(seed=2)
    grid = np.round(obs * 10).astype(np.int64)
    ds = r4.Dataset(grid, act > 0, ratings, lengths)
    a = ds.to_arrays()
    np.testing.assert_array_equal(a["obs"], grid.astype(np.float32))
    np.testing.assert_array_equal(a["act"], (act > 0).astype(np.float32))
    # The file loader reads the same integers the same way.
    p = tmp_path / "ints.npz"
    np.savez(p, obs=grid, act=(act > 0).astype(np.uint8), rating=ratings + 1, len=lengths)
    back = r4.Dataset.load(p, rating_base=1)
    np.testing.assert_array_equal(back.to_arrays()["obs"], a["obs"])
    # A scale that starts at 1, as Dataset.load(rating_base=1) takes it.
    one_based = r4.Dataset(obs, act, ratings + 1, lengths, rating_base=1)
    assert list(one_based.ratings) == list(ratings)
    assert list(back.ratings) == list(ratings)
    with pytest.raises(r4.DataError, match="rating_base"):
        r4.Dataset(obs, act, ratings, lengths, rating_base=1)
    with pytest.raises(r4.DataError, match="rating_base"):
        r4.Dataset(obs, act, ratings - 1, lengths)
    # Strings are still refused.
    with pytest.raises(r4.DataError, match="dtype"):
        r4.Dataset(obs.astype(str), act, ratings, lengths)


def test_from_trajectories():
    rng = np.random.default_rng(0)
    obs = [rng.normal(size=(t, 3)) for t in (4, 7, 5)]
    act = [rng.normal(size=(t, 1)) for t in (4, 7, 5)]
    ds = r4.from_trajectories(obs, act, [0, 1, 1])
    assert list(ds.lengths) == [4, 7, 5] and ds.horizon == 7
    np.testing.assert_array_equal(ds.to_arrays()["obs"][1], obs[1].astype(np.float32))
    with pytest.raises(r4.DataError):
        r4.from_trajectories(obs, act[:2], [0, 1, 1])


@pytest.mark.parametrize("case", [
    "nan", "inf in act", "length above H", "length 0", "ratings shape", "negative rating",
    "float ratings", "obs 2-d", "act shape", "object obs", "one class", "missing class",
    "true_return shape",
])
def test_bad_arrays(case):
    obs, act, ratings, lengths, ret = synthetic(seed=2)
    kw = dict(obs=obs, act=act, ratings=ratings, lengths=lengths, true_return=None)
    if case == "nan":
        kw["obs"] = obs.copy()
        kw["obs"][3, 0, 1] = np.nan
    elif case == "inf in act":
        kw["act"] = act.copy()
        kw["act"][1, 0, 0] = np.inf
    elif case == "length above H":
        kw["lengths"] = lengths.copy()
        kw["lengths"][0] = obs.shape[1] + 1
    elif case == "length 0":
        kw["lengths"] = lengths.copy()
        kw["lengths"][2] = 0
    elif case == "ratings shape":
        kw["ratings"] = ratings[:-1]
    elif case == "negative rating":
        kw["ratings"] = ratings.copy()
        kw["ratings"][0] = -1
    elif case == "float ratings":
        kw["ratings"] = ratings.astype(np.float64)
    elif case == "obs 2-d":
        kw["obs"] = obs[0]
    elif case == "act shape":
        kw["act"] = act[:, :-1]
    elif case == "object obs":
        kw["obs"] = obs.astype(object)
    elif case == "one class":
        kw["ratings"] = np.zeros_like(ratings)
    elif case == "missing class":
        kw["ratings"] = np.where(ratings == 1, 2, ratings)
    else:
        kw["true_return"] = ret[:3]
    with pytest.raises(r4.DataError) as e:
        r4.Dataset(**kw)
    assert isinstance(e.value, ValueError) and str(e.value)
    if case == "nan":
        assert "trajectory 3" in str(e.value)


@pytest.mark.parametrize("dtype", [np.float16, np.complex64, np.str_])
def test_unsupported_dtypes_are_named_with_what_is_accepted(dtype):
    obs, act, ratings, lengths, _ = synthetic(seed=2)
    bad = obs.astype(dtype)
    with pytest.raises(r4.DataError) as e:
        r4.Dataset(bad, act, ratings, lengths)
    msg = str(e.value)
    assert f"`obs` has dtype {bad.dtype};" in msg, msg
    assert "expected float32, float64, integers or booleans" in msg and ".astype(numpy.float32)" in msg


def test_padding_is_not_read():
    obs, act, ratings, lengths, _ = synthetic(seed=3)
    obs = obs.copy()
    i = int(np.argmin(lengths))
    obs[i, lengths[i]:] = np.nan
    ds = r4.Dataset(obs, act, ratings, lengths)
    assert np.all(np.isfinite(ds.to_arrays()["obs"]))


def test_load_errors(tmp_path):
    # A missing file: an r4 error that is also Python's own.
    for missing in [tmp_path / "missing.npz"]:
        with pytest.raises(r4.MissingFileError) as e:
            r4.Dataset.load(missing)
        assert isinstance(e.value, FileNotFoundError) and isinstance(e.value, r4.Error)
        assert e.value.errno == 2 and "missing.npz" in str(e.value)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 garbage")
    with pytest.raises(r4.DataError):
        r4.Dataset.load(bad)
    obs, act, ratings, lengths, _ = synthetic(seed=4)
    p = tmp_path / "ok.npz"
    r4.Dataset(obs, act, ratings, lengths).save(p)
    with pytest.raises(r4.DataError, match="input limit"):
        r4.Dataset.load(p, max_input_bytes=100)


def test_csv_as_the_cli_reads_it(r4_bin, tmp_path):
    import json
    import subprocess
    from conftest import ROOT

    path = ROOT / "r4-train" / "tests" / "data" / "example.csv"
    ds = r4.Dataset.load(path)
    assert len(ds) > 0 and ds.num_classes >= 2
    out = subprocess.run([str(r4_bin), "certify", str(path), "--json"], capture_output=True, text=True)
    assert out.returncode in (0, 1), out.stderr
    assert json.loads(out.stdout)["trajectories"] == len(ds)
    bad = tmp_path / "bad.csv"
    bad.write_text(path.read_text().replace("\n", "\nnot,a,row\n", 1))
    with pytest.raises(r4.DataError, match="line"):
        r4.Dataset.load(bad)


def test_flat_step_arrays_ratings_files_and_scales(tmp_path):
    """A D4RL/Minari-style flat file, a separate 1-based ratings CSV, and a
    warning (not an error) for an unused level."""
    obs, act, ratings, lengths, ret = synthetic(seed=3)
    padded = r4.Dataset(obs, act, ratings, lengths, ret)
    steps_o = np.concatenate([obs[i, : lengths[i]] for i in range(len(lengths))])
    steps_a = np.concatenate([act[i, : lengths[i]] for i in range(len(lengths))])
    terminals = np.zeros(len(steps_o), dtype=bool)
    terminals[np.cumsum(lengths) - 1] = True
    flat = tmp_path / "flat.npz"
    np.savez(flat, observations=steps_o, actions=steps_a, terminals=terminals)
    with pytest.raises(r4.DataError, match="no ratings"):
        r4.Dataset.load(flat)
    unrated = r4.Dataset.load(flat, require_ratings=False)
    assert len(unrated) == len(lengths) and unrated.num_classes == 0
    # Saved, it stays unrated (not one class of rating 0).
    unrated.save(tmp_path / "unrated.npz")
    with pytest.raises(r4.DataError, match="no ratings"):
        r4.Dataset.load(tmp_path / "unrated.npz")
    back = r4.Dataset.load(tmp_path / "unrated.npz", require_ratings=False)
    assert back.num_classes == 0
    np.testing.assert_array_equal(back.to_arrays()["obs"], unrated.to_arrays()["obs"])
    csv = tmp_path / "ratings.csv"
    csv.write_text("trajectory,rating\n" + "".join(f"{i},{r + 1}\n" for i, r in enumerate(ratings)))
    ds = r4.Dataset.load(flat, ratings=csv, rating_base=1, strict=True)
    a, b = ds.to_arrays(), padded.to_arrays()
    for k in ("obs", "act", "ratings", "lengths"):
        np.testing.assert_array_equal(a[k], b[k])
    # Read as 0-based, level 0 is unused: a warning, and the same classes.
    with pytest.warns(UserWarning, match="rating_base"):
        ds = r4.Dataset.load(flat, ratings=csv)
    np.testing.assert_array_equal(ds.to_arrays()["ratings"], ratings)
    with pytest.raises(r4.DataError, match="strict"):
        r4.Dataset.load(flat, ratings=csv, strict=True)


def test_pickle_copy_and_equality(tmp_path):
    import copy
    import pickle

    obs, act, ratings, lengths, ret = synthetic(seed=4)
    padded = r4.Dataset(obs, act, ratings, lengths, ret)
    # Flat step arrays carry a layout (for writing rewards back): kept too.
    steps_o = np.concatenate([obs[i, : lengths[i]] for i in range(len(lengths))])
    terminals = np.zeros(len(steps_o), dtype=bool)
    terminals[np.cumsum(lengths) - 1] = True
    np.savez(tmp_path / "flat.npz", observations=steps_o, terminals=terminals)
    unrated = r4.Dataset.load(tmp_path / "flat.npz", require_ratings=False)
    for ds in (padded, unrated):
        for back in (pickle.loads(pickle.dumps(ds)), copy.copy(ds), copy.deepcopy(ds)):
            assert isinstance(back, r4.Dataset) and back == ds
            a, b = back.to_arrays(), ds.to_arrays()
            for k in ("obs", "act", "ratings", "lengths"):
                np.testing.assert_array_equal(a[k], b[k])
    assert padded != unrated and padded != "data"
    assert padded != r4.Dataset(obs, act, (np.asarray(ratings) + 1) % 3, lengths, ret)
    # A tampered state is refused as data, never a crash.
    fn, (state,) = padded.__reduce__()
    for key, value in [("offsets", [0, 10 ** 9]), ("horizon", 0), ("obs", np.zeros(3, np.float32))]:
        with pytest.raises(r4.DataError):
            fn({**state, key: value})
