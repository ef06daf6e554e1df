"""r4.certify (the keys and values of `r4 certify --json`), r4.OnlineLearner,
r4.FeedbackSchedule and r4.metrics."""

from __future__ import annotations

import json

import numpy as np
import pytest

import r4
from conftest import run, synthetic


def _without_timing(d):
    d = json.loads(json.dumps(d))
    d["solver"].pop("seconds", None)
    d.pop("data", None)
    if d.get("membership"):
        d["membership"].pop("model", None)
    return d


@pytest.mark.parametrize("flags,kw", [
    ([], {}),
    (["--state-only", "--constant", "--gamma", "0.9"], {"state_only": True, "constant": True, "gamma": 0.9}),
])
def test_certify_matches_cli(flags, kw, arm_npz, r4_bin):
    p = run([r4_bin, "certify", "--data", arm_npz, "--json", *flags], ok=(0, 1))
    cli = json.loads(p.stdout)
    mine = r4.certify(r4.Dataset.load(arm_npz), **kw)
    assert p.returncode == (0 if mine["feasible"] else 1)
    assert set(mine) == set(cli)
    assert _without_timing(mine) == _without_timing(cli)


def test_certify_linear_model(tmp_path, r4_bin):
    obs, act, ratings, lengths, ret = synthetic(n=40, classes=2, seed=7)
    ds = r4.Dataset(obs, act, ratings, lengths)
    p = tmp_path / "d.npz"
    ds.save(p)
    rep = r4.certify(ds)
    assert rep["feasible"] is True and len(rep["w"]) == 7
    lin = r4.train(ds, linear=True, ensemble=1, steps=200, progress=False)
    with pytest.raises(r4.CertifyError, match="constant"):
        r4.certify(ds, model=lin.model)  # ragged lengths: the bias needs a constant feature
    with_model = r4.certify(ds, model=lin.model, constant=True)
    m = with_model["membership"]
    assert set(m) >= {"inside", "violating_pairs", "total_pairs", "w"}
    lin.save(tmp_path / "lin.r4")
    cli = json.loads(run([r4_bin, "certify", p, "--json", "--constant", "--model", tmp_path / "lin.r4"],
                         ok=(0, 1)).stdout)
    assert _without_timing(cli) == _without_timing(with_model)
    deep = r4.train(ds, hidden=[4], ensemble=1, steps=5, progress=False)
    with pytest.raises(r4.CertifyError, match="hidden"):
        r4.certify(ds, model=deep.model)
    with pytest.raises(r4.CertifyError):
        r4.certify(ds, gamma=-1.0)


def test_online_learner():
    obs, act, ratings, lengths, _ = synthetic(n=30, seed=8)
    ol = r4.OnlineLearner(5, 2, hidden=[16], ensemble=2, segment_len=4, seed=1)
    assert ol.train(5) is None and ol.to_model() is None and ol.dataset() is None
    for i in range(30):
        ol.add(obs[i, : lengths[i]], act[i, : lengths[i]], int(ratings[i]))
    assert ol.labels == 30 and ol.classes == [0, 1, 2]
    loss = ol.train(20)
    assert loss is not None and np.isfinite(loss) and ol.steps_done == 20
    episodes = [(obs[i, : lengths[i]], act[i, : lengths[i]]) for i in range(5)]
    qs = ol.select_queries(episodes, 3)
    assert len(qs) == 3
    for e, s, n in qs:
        assert 0 <= e < 5 and n <= 4 and s + n <= lengths[e]
    r = ol.relabel(obs[0, : lengths[0]], act[0, : lengths[0]])
    assert r.dtype == np.float32 and r.shape == (lengths[0],)
    m = ol.to_model()
    assert m.info["members"] == 2
    # relabel gives the rewards of the model file, its output scale included.
    assert m.info["output_scale"] != 1.0
    np.testing.assert_allclose(m.reward(obs[0, : lengths[0]], act[0, : lengths[0]]),
                               r, rtol=1e-5, atol=1e-6)
    assert len(ol.dataset()) == 30
    with pytest.raises(r4.DataError):
        ol.add(obs[0, :3, :4], act[0, :3], 1)
    with pytest.raises(r4.DataError):
        ol.add(np.full((3, 5), np.nan), act[0, :3], 1)
    with pytest.raises(r4.ConfigError):
        r4.OnlineLearner(5, 2, segment_len=0)
    with pytest.raises(TypeError):
        r4.OnlineLearner(5, 2, bogus=1)


def test_feedback_schedule():
    s = r4.FeedbackSchedule([10, 20], 2, 5)
    due = [s.due(t) for t in range(0, 80)]
    assert sum(due) == 5 and s.used == 5 and s.remaining == 0
    with pytest.raises(r4.ConfigError):
        r4.FeedbackSchedule([0], 1, 1)


def test_metrics():
    from r4.metrics import pairwise_accuracy, tau_b
    assert tau_b([1, 2, 3.0], [10, 20, 30.0]) == 1.0
    assert tau_b(np.array([1.0, 2, 3]), np.array([3.0, 2, 1])) == -1.0
    assert tau_b([1.0, 1.0], [1.0, 2.0]) is None
    # Ties as scipy.stats.kendalltau: x = [1, 2, 2, 3], y = [1, 3, 2, 4].
    assert tau_b([1.0, 2, 2, 3], [1.0, 3, 2, 4]) == pytest.approx(0.9128709291752769)
    assert pairwise_accuracy([0.1, 0.5, 0.9], [0, 1, 2]) == 1.0
    assert pairwise_accuracy([0.5, 0.5], [0, 1]) == 0.5
    with pytest.raises(r4.DataError):
        tau_b([1.0, 2.0], [1.0])
    with pytest.raises(r4.DataError):
        tau_b([1.0, np.nan], [1.0, 2.0])
    with pytest.raises(r4.DataError):
        pairwise_accuracy([1.0, 2.0], [0.5, 1.0])
