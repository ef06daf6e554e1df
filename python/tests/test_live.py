"""r4.collect, r4.studio and r4.online against a real `r4 studio --live`
(R4_BIN): rollouts in the layout the studio reads, batches submitted and
rated, a teacher that hands back each rating and survives a studio restart."""

import json
import os
import socket
import time

import numpy as np
import pytest

import r4
import r4.online
import r4.studio

TOKEN = "0123456789abcdef0123456789abcdef"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Line:
    """A tiny env: x moves by the action; reward -|x|."""

    render_mode = "rgb_array"

    def __init__(self):
        import gymnasium as gym
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = gym.spaces.Box(-10.0, 10.0, (2,), np.float32)
        self.x, self.t = 0.0, 0

    def reset(self, seed=None):
        rng = np.random.default_rng(seed)
        self.x, self.t = float(rng.uniform(-1, 1)) if seed is not None else 0.5, 0
        return np.array([self.x, 0.0], np.float32), {}

    def step(self, a):
        self.x += float(np.asarray(a).reshape(-1)[0])
        self.t += 1
        return np.array([self.x, self.t], np.float32), -abs(self.x), False, self.t >= 7, {}

    def render(self):
        img = np.zeros((4, 6, 3), np.uint8)
        img[:, :, 0] = self.t
        return img


def test_collect_records_episodes_with_frames(tmp_path):
    env = Line()
    ro = r4.collect(env, policy=lambda o: np.array([-0.1], np.float32), n=3, seed=0)
    assert len(ro) == 3 and ro.obs.shape == (3, 7, 2) and ro.act.shape == (3, 7, 1)
    assert ro.frames.shape == (3, 7, 4, 6, 3) and ro.frames.dtype == np.uint8
    # Frame t shows obs[t]: rendered before the step.
    assert [int(ro.frames[0, t, 0, 0, 0]) for t in range(7)] == list(range(7))
    assert np.all(ro.len == 7) and np.all(ro.true_return < 0)
    p = tmp_path / "r.npz"
    ro.save(p)
    with np.load(p) as z:
        assert set(z.files) == {"obs", "act", "len", "true_return", "frames"}
    # What r4 train and r4 studio read.
    assert len(r4.Dataset.load(str(p), require_ratings=False)) == 3
    # A horizon cuts episodes; SB3-style objects act through predict().

    class Predicts:
        def predict(self, obs, deterministic=False):
            return np.array([0.2], np.float32), None

    short = r4.collect(env, policy=Predicts(), n=2, horizon=3, render=False)
    assert short.obs.shape == (2, 3, 2) and short.frames is None
    assert np.allclose(short.act, 0.2)
    with pytest.raises(ValueError, match="rgb_array"):
        env.render_mode = None
        r4.collect(env, n=1)


@pytest.fixture()
def studio(tmp_path):
    if not os.environ.get("R4_BIN"):
        pytest.fail("R4_BIN must name the r4 command (scripts/python-tests.sh sets it)")
    port = free_port()
    project = tmp_path / "project"
    s = r4.studio.launch(project, port=port, token=TOKEN, classes=3)
    yield s
    s.stop()


def windows(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        o = rng.normal(size=(5, 10)).astype(np.float32)
        a = rng.normal(size=(5, 2)).astype(np.float32)
        out.append((o, a, float(rng.normal()), None))
    return out


def rate(client, traj, rating, rater="ann"):
    import urllib.request
    req = urllib.request.Request(client.url + "/api/rate", method="POST",
                                 data=json.dumps({"traj": traj, "rating": rating, "rater": rater}).encode(),
                                 headers={"X-R4-Token": client.token, "Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


def wait_for(cond, what, timeout=30):
    t0 = time.time()
    while time.time() - t0 < timeout:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def test_client_submits_and_hears_ratings(studio):
    c = studio.client()
    assert r4.studio.StudioClient.from_project(studio.project).token == TOKEN
    landed = c.submit("b0", r4.Rollouts.from_windows(windows(3, 0)), priority=[1, 2, 3])
    assert landed == {"first": 0, "count": 3, "existed": False}
    assert c.submit("b0", r4.Rollouts.from_windows(windows(3, 0)))["existed"]
    assert c.state()["trajectories"] == 3
    rate(c, 2, 1)
    got = c.ratings(cursor=0)
    assert got["cursor"] == 1 and got["pending"] == 2
    assert got["ratings"] == [{"traj": 2, "batch": "b0", "row": 2, "rating": 1, "raters": 1}]
    with pytest.raises(r4.studio.StudioError, match="400"):
        c.submit("bad name", r4.Rollouts.from_windows(windows(1, 1)))


def test_studio_teacher_hands_back_ratings_across_a_restart(studio, tmp_path):
    c = studio.client()
    t = r4.online.StudioTeacher(c, run="job", wait=2.0, retry=0.2)
    try:
        ids = t.ask(windows(3, 0))
        assert ids == [0, 1, 2] and t.pending == 3
        wait_for(lambda: c.state()["trajectories"] == 3, "the batch to land")
        rate(c, 1, 2)
        got = wait_for(t.answers, "the first answer")
        assert got == [(1, 2)] and t.pending == 2
        # The studio goes away and comes back on the same port: the teacher
        # keeps asking, and nothing is lost or asked twice.
        port = int(studio.base.rsplit(":", 1)[1])
        studio.proc.kill()
        studio.proc.wait()
        assert t.ask(windows(2, 1)) == [3, 4]
        time.sleep(0.5)
        back = r4.studio.launch(studio.project, port=port, token=TOKEN)
        try:
            wait_for(lambda: back.client().state()["trajectories"] == 5, "the second batch after the restart")
            rate(back.client(), 4, 0)
            rate(back.client(), 0, 1)
            seen = {}
            wait_for(lambda: seen.update(t.answers()) or len(seen) == 2, "two more answers")
            assert seen == {4: 0, 0: 1}
            # A correction: a rater changes a rating.
            rate(back.client(), 0, 2)
            assert wait_for(t.answers, "the correction") == [(0, 2)]
            s = t.stats()
            assert (s["asked"], s["answered"], s["pending"], s["errors"]) == (5, 3, 2, 0)
            assert s["latency_median"] is not None and s["latency_median"] >= 0
            # A job started again with the same run name sends its first batch
            # again: nothing new, and every rating so far comes back.
            again = r4.online.StudioTeacher(back.client(), run="job", wait=1.0, retry=0.2)
            try:
                again.ask(windows(3, 0))
                seen2 = {}
                wait_for(lambda: seen2.update(again.answers()) or len(seen2) == 2, "the earlier ratings")
                assert seen2 == {1: 2, 0: 2}
                assert back.client().state()["trajectories"] == 5
            finally:
                again.close()
        finally:
            back.stop()
    finally:
        t.close()


def test_threshold_teacher_rates_at_once_and_rebins():
    t = r4.online.ThresholdTeacher([-10.0, -5.0])
    assert t.ask([(None, None, -12.0, None), (None, None, -5.0, None)]) == [0, 1]
    assert t.answers() == [(0, 0), (1, 2)] and t.answers() == [] and t.pending == 0
    assert t.rebin([-20.0]) == [1, 1]
