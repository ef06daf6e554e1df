#!/usr/bin/env python3
"""SAC with ratings gathered while it learns (the R4 paper's online
experiment), judged by the true return.

The loop follows the R4 authors' `train_online.py`: SB3's SAC collects one
step at a time; the reward of every stored transition comes from the current
reward model (`r4.OnlineLearner`, an ensemble of 3, 10 groups per batch);
once `--per-round` episodes exist and then at the steps a
`r4.FeedbackSchedule` gives (`--gaps`), `--per-round` windows of
`--window` steps are picked from the last 50 episodes (stratified by
predicted return; best-predicted or uniform windows) and rated by a
simulated teacher that thresholds the window's true return: `--bins` (by
default bins 5 wide from -60 to -5, 13 classes) while fewer than
`--switch-at` labels exist, then `--coarse-bins` (by default the paper's
Reacher bins -40, -25, -10), and at the switch the labels given so far are
re-binned into the coarse bins (`OnlineLearner.set_ratings`, weights kept),
as the authors' `redistribute_preferences` does; `--switch-at 0` keeps the
fine bins throughout;
before each reward update the optimiser restarts and the update takes
`--reward-steps × labels / budget` steps, as theirs does; then the whole
replay buffer is relabelled. `true` is the same loop on the task's reward.

Differences from the authors' script, all stated in docs/policy.md: Gymnasium
MuJoCo instead of DeepMind Control, 100 SAC random warm-up steps, and fine
bins throughout (they use fine bins until 40 labels, then coarse ones; with
the paper's coarse Reacher bins alone every early window falls in the worst
class and no reward is ever learned: results/reacher_online_coarse_bins).

    python examples/policy/online.py --env Reacher-v5 --seeds 0-4 --steps 20000 \\
        --out results/reacher_online --jobs 2
"""

from __future__ import annotations

import argparse
import collections
import json
import time
from pathlib import Path

from typing import Optional

import numpy as np

from common import (ONLINE_METHODS, evaluate, one_thread, parse_list, pending_jobs, run_csv, run_jobs,
                    summarize, write_csv)


def run_one(env_name: str, method: str, seed: int, steps: int, budget: int, per_round: int,
            gaps: list, window: int, bins: list, reward_steps: int, eval_every: int,
            eval_episodes: int, out: Path, learning_starts: int = 100, coarse_bins: Optional[list] = None,
            switch_at: int = 0, final_episodes: Optional[int] = None, studio: Optional[str] = None,
            update_every: int = 1000) -> Path:
    """One run. With ``studio`` (a live studio's project folder) people rate the
    windows (``r4.online.StudioTeacher``): the loop never waits for them, adds
    each rating as it arrives, and updates the reward once a round is answered
    or ``update_every`` steps after the last update, whichever comes first."""
    path = run_csv(out, method, seed)
    if path.exists():
        return path
    one_thread()
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import Logger

    import r4
    import r4.online
    import r4.studio

    t0 = time.time()
    env = gym.make(env_name)
    env.action_space.seed(seed)
    agent = SAC("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    agent.set_logger(Logger(folder=None, output_formats=[]))
    buf = agent.replay_buffer
    d, k = env.observation_space.shape[0], env.action_space.shape[0]
    learner = schedule = None
    if method not in ONLINE_METHODS:
        raise SystemExit(f"unknown method {method}; methods: {', '.join(ONLINE_METHODS)}")
    if ONLINE_METHODS[method] is not None:
        learner = r4.OnlineLearner(d, k, ensemble=3, batch=10, segment_len=window, recent=50, seed=seed,
                                   **ONLINE_METHODS[method])
        schedule = r4.FeedbackSchedule(gaps, per_round, budget)
    low, high = env.action_space.low, env.action_space.high
    episodes = collections.deque(maxlen=50)
    rows = [(method, seed, 0, evaluate(agent, env_name, eval_episodes, seed), eval_episodes, 0.0, 0)]
    updates = []
    trained = False
    labels = 0
    window_returns = []  # the true return of every rated window, for the re-binning
    if studio is None:
        teacher = r4.online.ThresholdTeacher(bins)
    else:
        teacher = r4.online.StudioTeacher(r4.studio.StudioClient.from_project(studio), run=f"{method}-seed{seed}")
    coarse = studio is None and switch_at > 0 and coarse_bins is not None
    switched = False
    asked = {}  # query id -> (obs, act) of the window
    labelled = []  # query ids in the order the learner holds their labels
    ratings_of = {}  # query id -> its class
    fresh, last_update = 0, 0
    obs, _ = env.reset(seed=seed)
    ep = ([], [], [])
    for t in range(1, steps + 1):
        if t <= learning_starts:
            action = env.action_space.sample()
        else:
            action, _ = agent.predict(obs, deterministic=False)
        nxt, r_true, term, trunc, info = env.step(action)
        if learner is None:
            r = float(r_true)
        elif trained:
            r = float(learner.relabel(np.asarray(obs, np.float32)[None], np.asarray(action, np.float32)[None])[0])
        else:
            r = 0.0
        info = dict(info)
        info["TimeLimit.truncated"] = bool(trunc and not term)
        buf.add(obs[None], nxt[None], agent.policy.scale_action(action)[None], np.array([r]),
                np.array([term or trunc]), [info])
        ep[0].append(np.asarray(obs, np.float32))
        ep[1].append(np.asarray(action, np.float32))
        ep[2].append(float(r_true))
        agent.num_timesteps += 1
        if t > learning_starts:
            agent.train(gradient_steps=1, batch_size=256)
        obs = nxt
        if term or trunc:
            episodes.append(tuple(np.array(x) for x in ep))
            ep = ([], [], [])
            obs, _ = env.reset()
        # The first round comes once `per_round` episodes exist (as in the
        # authors' loop); the schedule's gaps count from it.
        if schedule is not None and len(episodes) >= min(per_round, episodes.maxlen):
            n = schedule.due(t)
            if n > 0:
                if coarse and not switched and learner.labels >= switch_at:
                    # The fine-to-coarse switch: every label so far re-binned.
                    switched = True
                    learner.set_ratings(teacher.rebin(coarse_bins))
                    ratings_of.update(zip(labelled, learner_ratings(teacher, labelled)))
                eps = list(episodes)
                windows = []
                for e, s, ln in learner.select_queries([(o, a) for o, a, _ in eps], n):
                    g = float(eps[e][2][s:s + ln].sum())
                    window_returns.append(g)
                    windows.append((eps[e][0][s:s + ln], eps[e][1][s:s + ln], g, None))
                # Earlier windows first in the studio's queue.
                for q, w in zip(teacher.ask(windows, priority=[-float(len(asked) + k) for k in range(len(windows))]),
                                windows):
                    asked[q] = w[:2]
        if learner is not None:
            # Ratings as they arrive: new ones join the learner, a changed one
            # (a rater corrected it) replaces its label.
            corrected = False
            for q, c in teacher.answers():
                if q in ratings_of:
                    corrected |= ratings_of[q] != c
                else:
                    learner.add(asked[q][0], asked[q][1], c)
                    labelled.append(q)
                    fresh += 1
                ratings_of[q] = c
            if corrected:
                learner.set_ratings([ratings_of[q] for q in labelled])
            if fresh and (teacher.pending == 0 or t - last_update >= update_every):
                fresh, last_update = 0, t
                labels = learner.labels
                learner.reset_optimizer()
                loss = learner.train(max(1, reward_steps * labels // budget))
                if loss is not None:
                    trained = True
                    size = buf.buffer_size if buf.full else buf.pos
                    acts = low + 0.5 * (buf.actions[:size, 0].astype(np.float64) + 1.0) * (high - low)
                    buf.rewards[:size, 0] = learner.relabel(buf.observations[:size, 0].astype(np.float32),
                                                            acts.astype(np.float32))
                update = {"step": t, "labels": labels, "classes": learner.classes, "loss": loss,
                          "bins": "studio" if studio else ("coarse" if switched else "fine")}
                if studio:
                    update.update(teacher.stats())
                    print(f"{method} seed {seed} step {t}: reward updated on {labels} labels; "
                          f"{update['pending']} queries pending, median rating latency "
                          f"{fmt_seconds(update['latency_median'])}", flush=True)
                updates.append(update)
        if t % eval_every == 0 or t == steps:
            n_ep = (final_episodes or eval_episodes) if t == steps else eval_episodes
            g = evaluate(agent, env_name, n_ep, seed)
            rows.append((method, seed, t, g, n_ep, round(time.time() - t0, 1), labels))
            print(f"{method} seed {seed} step {t}: true return {g:.2f}, labels {labels}", flush=True)
    teacher.close()
    write_csv(path, ["method", "seed", "step", "true_return", "episodes", "seconds", "labels"], rows)
    path.with_suffix(".json").write_text(json.dumps(
        {"method": method, "seed": seed, "env": env_name, "steps": steps, "r4_version": r4.__version__,
         "options": ONLINE_METHODS[method], "seconds": round(time.time() - t0, 1), "updates": updates}))
    return path


def learner_ratings(teacher, labelled: list) -> list:
    """The classes the simulated teacher now gives the labelled queries."""
    return [teacher.rate(teacher.returns[q]) for q in labelled]


def fmt_seconds(s) -> str:
    return "–" if s is None else f"{s:.1f} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="Reacher-v5")
    ap.add_argument("--methods", default="true,r4,default,rbrl")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--budget", type=int, default=100)
    ap.add_argument("--per-round", type=int, default=10)
    ap.add_argument("--gaps", default="1000,1000,1000,2000,2000,2000,2000,3000",
                    help="steps between feedback rounds, after the first (the last repeats)")
    ap.add_argument("--window", type=int, default=50)
    ap.add_argument("--bins", default="-60,-55,-50,-45,-40,-35,-30,-25,-20,-15,-10,-5",
                    help="true-return thresholds of a window (default: fine bins of 5, 13 classes; "
                         "the paper's coarse Reacher bins are -40,-25,-10)")
    ap.add_argument("--coarse-bins", default="-40,-25,-10",
                    help="the thresholds from --switch-at labels on")
    ap.add_argument("--switch-at", type=int, default=40,
                    help="labels after which the coarse bins apply (0: fine bins throughout)")
    ap.add_argument("--final-episodes", type=int, default=50)
    ap.add_argument("--reward-steps", type=int, default=1000)
    ap.add_argument("--eval-every", type=int, default=2000)
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--run", nargs=2, metavar=("METHOD", "SEED"))
    ap.add_argument("--teacher", choices=["simulated", "studio"], default="simulated",
                    help="who rates: thresholds of the true return, or people in a live studio")
    ap.add_argument("--studio", type=Path, help="with --teacher studio: the project folder of "
                    "`r4 studio --live` (its server.json says where it serves)")
    ap.add_argument("--update-every", type=int, default=1000,
                    help="with --teacher studio: steps after which a reward update uses the "
                         "ratings that have arrived, even while others are pending")
    a = ap.parse_args()
    if (a.teacher == "studio") != (a.studio is not None):
        raise SystemExit("--teacher studio and --studio PROJECT go together")
    gaps, bins = parse_list(a.gaps, int), parse_list(a.bins, float)
    coarse = parse_list(a.coarse_bins, float)
    if a.run:
        run_one(a.env, a.run[0], int(a.run[1]), a.steps, a.budget, a.per_round, gaps, a.window, bins,
                a.reward_steps, a.eval_every, a.eval_episodes, a.out, coarse_bins=coarse,
                switch_at=a.switch_at, final_episodes=a.final_episodes,
                studio=None if a.studio is None else str(a.studio), update_every=a.update_every)
        return
    if a.studio is not None:
        # People rate one run at a time.
        for m in parse_list(a.methods):
            for sd in parse_list(a.seeds, int):
                run_one(a.env, m, sd, a.steps, a.budget, a.per_round, gaps, a.window, bins, a.reward_steps,
                        a.eval_every, a.eval_episodes, a.out, coarse_bins=coarse, switch_at=a.switch_at,
                        final_episodes=a.final_episodes, studio=str(a.studio), update_every=a.update_every)
        return
    common = ["--env", a.env, "--steps", str(a.steps), "--budget", str(a.budget), "--per-round",
              str(a.per_round), "--gaps", a.gaps, "--window", str(a.window), "--bins=" + a.bins,
              "--reward-steps", str(a.reward_steps), "--eval-every", str(a.eval_every),
              "--eval-episodes", str(a.eval_episodes), "--coarse-bins=" + a.coarse_bins,
              "--switch-at", str(a.switch_at), "--final-episodes", str(a.final_episodes), "--out", str(a.out)]
    jobs = pending_jobs(a.out, a.methods, a.seeds, common, ONLINE_METHODS)
    run_jobs(Path(__file__), jobs, a.jobs)
    print(summarize(a.out, f"{a.env}: SAC with online ratings (budget {a.budget})"))


if __name__ == "__main__":
    main()
