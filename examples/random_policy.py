"""A random policy in StickSlip/Navigate-v0 (pip install 'stickslip_mj[rl]')."""

import gymnasium

import stickslip_mj.apps.env  # noqa: F401  (registers StickSlip/Navigate-v0)

env = gymnasium.make("StickSlip/Navigate-v0", scenario="paper_sim", t_end=0.5)
obs, info = env.reset(seed=0)
done, total = False, 0.0
while not done:
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    total += reward
    done = terminated or truncated
print(f"t = {info['t']:.2f} s, distance {info['distance'] * 1e3:.2f} mm, return {total:.3f}")
