"""The favoured-direction controller as a policy: `stickslip navigate --model physics` again."""

import gymnasium

from stickslip_mj.apps.env import ControllerPolicy

env = gymnasium.make("StickSlip/Navigate-v0", scenario="paper_sim", t_end=1.0)
policy = ControllerPolicy(env, "favoured")
obs, info = env.reset(options={"start": "scenario"})
done, total = False, 0.0
while not done:
    obs, reward, terminated, truncated, info = env.step(policy(obs))
    total += reward
    done = terminated or truncated
print(f"t = {info['t']:.2f} s, distance {info['distance'] * 1e3:.2f} mm, return {total:.3f}")
