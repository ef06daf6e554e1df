"""From rollouts to a learned reward inside a Gymnasium loop (the README's example).

    pip install ./python "gymnasium[mujoco]"
    python python/examples/quickstart.py
"""
import gymnasium as gym, numpy as np, r4
from r4.gym import LearnedReward

env, rng = gym.make("Reacher-v5"), np.random.default_rng(0)
obs, act, ret = [], [], []
for ep in range(60):                               # rollouts of a random policy
    o, _ = env.reset(seed=ep); os_, as_, g = [], [], 0.0
    for t in range(50):
        a = rng.uniform(-1, 1, 2).astype(np.float32); os_.append(o); as_.append(a)
        o, r, *_ = env.step(a); g += r
    obs.append(np.array(os_)); act.append(np.array(as_)); ret.append(g)
ratings = np.searchsorted(np.quantile(ret, [1/3, 2/3]), ret)   # stand-in for a person's bad/ok/good
model = r4.train(r4.from_trajectories(obs, act, ratings), steps=300).model
env = LearnedReward(env, model)                    # reward = model.reward(s_t, a_t)
o, _ = env.reset(seed=0)
o, r, term, trunc, info = env.step(env.action_space.sample())  # info["env_reward"] keeps the task's

print(f"learned reward {r:.3f}, environment's reward {info['env_reward']:.3f}")
