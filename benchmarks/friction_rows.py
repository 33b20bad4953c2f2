"""Stuck feet: the friction rows' per-step gain, the chatter it causes above 2, and the creep.

A friction row of MuJoCo's soft contact has no position error: its reference acceleration is
-b v_t. Solved against its regulariser R_f, the row's velocity after one step is v_t (1 - g),
with the closed-loop gain g = b dt A_t / (A_t + R_f) (A_t the row's inverse inertia). Above
g = 2 the row overshoots every step, the force hits the friction cone and a stuck foot
chatters: the force flips between +-mu N, the foot's velocity between +-mu N dt / (2 m_tip).
Model 0.2.0 damped the friction rows as the normal row (b = c_n w / d) at impratio 100: g = 15.

1. The chatter: per step, 10 ms at rest at 0 V, every foot: the largest |F_t| / (mu F_n) and the
   largest foot speed, with g read off MuJoCo's constraint data, for the 0.2.0 formulation at
   several timesteps and impratios, with the tip mass raised 10x, and for this model's (the
   friction rows' own deadbeat damping, g = 1, model.friction_solref).
2. The creep with g = 1: a foot holding F creeps at F R_f dt A_t / (A_t + R_f). Tubes ramped to a
   hold that loads each foot to 0.78 mu N (tests/physics/test_contact.py), measured against that
   prediction for impratio 1e5 to 1e8.

    python benchmarks/friction_rows.py
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np
from mujoco import rollout

from stickslip_mj.physics.drive import axis_weights
from stickslip_mj.physics.model import (
    FOOT_GEOMS,
    FOOT_PAIRS,
    BuiltModel,
    build_model,
    friction_row_gains,
)
from stickslip_mj.physics.params import get_preset
from stickslip_mj.physics.sim import settled_state

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


def old_rows(built: BuiltModel) -> BuiltModel:
    """Model 0.2.0's friction rows: damped as the normal row (solreffriction = solref)."""
    m = built.model
    for p in FOOT_PAIRS:
        pid = m.pair(p).id
        m.pair_solreffriction[pid] = m.pair_solref[pid]
    return built


def _data(built: BuiltModel, state: np.ndarray) -> mujoco.MjData:
    d = mujoco.MjData(built.model)
    mujoco.mj_setState(built.model, d, state, FULL)
    mujoco.mj_forward(built.model, d)
    return d


def friction_gain(built: BuiltModel) -> float:
    """The largest friction-row gain b dt A / (A + R) at rest, from MuJoCo's constraint data."""
    return float(friction_row_gains(built.model, _data(built, settled_state(built))).max())


def at_rest(built: BuiltModel, duration: float = 0.01) -> tuple[float, float]:
    """Largest |F_t| / (mu F_n) and foot speed (m/s) over every step of ``duration`` at 0 V."""
    m = built.model
    d = _data(built, settled_state(built))
    feet = [m.body(g).id for g in FOOT_GEOMS]
    f6, v6 = np.zeros(6), np.zeros(6)
    ratio = speed = 0.0
    for _ in range(int(round(duration / m.opt.timestep))):
        mujoco.mj_step(m, d)
        for c in range(d.ncon):
            mujoco.mj_contactForce(m, d, c, f6)
            ratio = max(ratio, math.hypot(f6[1], f6[2]) / (d.contact.friction[c][0] * f6[0]))
        for b in feet:
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, v6, 0)
            speed = max(speed, math.hypot(v6[3], v6[4]))
    return ratio, speed


def creep(built: BuiltModel, hold_s: float = 0.2) -> tuple[np.ndarray, np.ndarray, float]:
    """Feet loaded by a held radial breathing.

    Returns:
        Per foot the load |F_t| (N) and the creep speed (m/s); the predicted creep speed per
        newton R_f dt A_t / (A_t + R_f) (m/s/N).
    """
    m = built.model
    dt = m.opt.timestep
    volts = 92.0 * axis_weights(built.preset.robot)[0] + 8.0 * np.array([1, 0, 1, 0, 1, 0])
    nramp = int(round(0.1 / dt))
    ramp = (np.arange(1, nramp + 1)[:, None] / nramp) * volts
    data = mujoco.MjData(m)
    state = rollout.rollout(m, data, settled_state(built)[None], ramp[None])[0][0, -1]
    hold = np.tile(volts, (int(round(0.02 / dt)), 1))[None]
    state = rollout.rollout(m, data, state[None], hold)[0][0, -1]

    def feet(s):
        d = _data(built, s)
        f6 = np.zeros(6)
        load = []
        for c in range(d.ncon):
            mujoco.mj_contactForce(m, d, c, f6)
            load.append(math.hypot(f6[1], f6[2]))
        return np.array([d.geom_xpos[m.geom(g).id][:2] for g in FOOT_GEOMS]), np.array(load), d

    x0, load, d = feet(state)
    for _ in range(int(round(hold_s / 0.02))):
        state = rollout.rollout(m, data, state[None], hold)[0][0, -1]
    x1, _, _ = feet(state)
    jac = d.efc_J.reshape(d.nefc, m.nv)
    minv_jt = np.zeros_like(jac)
    mujoco.mj_solveM(m, d, minv_jt, jac)
    row = d.contact.efc_address[0] + 1
    a = float(jac[row] @ minv_jt[row])
    r = float(d.efc_R[row])
    return load, np.hypot(*(x1 - x0).T) / hold_s, r * dt * a / (a + r)


def main() -> None:
    t0 = time.perf_counter()
    base = get_preset("nominal")
    robot = base.robot
    n = robot.total_mass * 9.81 / 3
    print("1. a robot at rest at 0 V, 10 ms, every step and foot")
    print(f"{'friction rows':>44s} | {'dt us':>5s} | {'impratio':>8s} | {'gain g':>7s} | "
          f"{'max |Ft|/muFn':>13s} | {'max foot um/s':>13s} | {'mu N dt/2m um/s':>15s}")
    cases = [("0.2.0: damped as the normal row", {}, False),
             ("0.2.0: damped as the normal row", dict(timestep=1e-6), False),
             ("0.2.0: damped as the normal row", dict(timestep=0.5e-6), False),
             ("0.2.0: damped as the normal row", dict(timestep=0.25e-6), False),
             ("0.2.0: damped as the normal row", dict(impratio=15.0), False),
             ("0.2.0: damped as the normal row", dict(impratio=10.0), False),
             ("0.2.0, tip mass x10", {}, True),
             ("this model: deadbeat (g = 1)", {}, None),
             ("this model: deadbeat (g = 1)", dict(timestep=0.5e-6), None)]
    for label, kw, heavy in cases:
        num = dict(dict(impratio=100.0) if heavy is not None else {}, **kw)
        built = build_model(base.with_numerics(**num))
        if heavy is not None:
            old_rows(built)
        if heavy:
            for g in FOOT_GEOMS:
                built.model.body_mass[built.model.body(g).id] *= 10.0
        m_tip = built.model.body_mass[built.model.body("foot0").id]
        g = friction_gain(built)
        ratio, speed = at_rest(built)
        v_star = robot.friction * n * built.model.opt.timestep / (2 * m_tip)
        print(f"{label:>44s} | {built.model.opt.timestep * 1e6:5.2f} | "
              f"{built.model.opt.impratio:8.3g} | {g:7.3f} | {ratio:13.3g} | "
              f"{speed * 1e6:13.3g} | {v_star * 1e6:15.1f}", flush=True)

    print("\n2. creep of a held, loaded foot with g = 1 (92 V x plus 8 V breathing, 0.2 s)")
    print(f"{'impratio':>8s} | {'load |Ft|/muFn':>14s} | {'creep nm/s':>10s} | "
          f"{'predicted nm/s':>14s} | {'share of a step per s':>21s}")
    stroke = robot.stroke
    for imp in (1e5, 1e6, 1e7, 1e8):
        built = build_model(base.with_numerics(impratio=imp))
        load, speed, per_newton = creep(built)
        print(f"{imp:8.0e} | {load.mean() / (robot.friction * n):14.3f} | "
              f"{speed.mean() * 1e9:10.3g} | {load.mean() * per_newton * 1e9:14.3g} | "
              f"{speed.max() / stroke:21.3%}", flush=True)
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
