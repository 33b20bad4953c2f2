"""The robot at rest: settled on its feet once per model, then placed rigidly at its start poses.

:func:`settled_state` lets the robots down onto the plate at zero volts with critically damped
tubes and contacts and keeps the result per model (keyed by what the rest depends on);
:func:`place` moves each robot of that state rigidly to its pose. Every episode starts there
(:class:`stickslip_mj.physics.sim.Runner`, which re-exports both).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.model import BUMPER_GROUP, CHANNELS, BuiltModel
from stickslip_mj.physics.trajectory import quat_from_yaw

SETTLE_TIME = 20e-3  # s at zero volts before an episode: the feet take their static loads
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


_SETTLED: dict[int, tuple[bytes, np.ndarray]] = {}


def _fingerprint(m: mujoco.MjModel) -> bytes:
    """What the rest state depends on, so a model changed in place is settled again."""
    parts = (m.opt.timestep, m.opt.impratio, m.opt.noslip_iterations, m.opt.integrator,
             m.opt.solver, m.opt.tolerance, m.opt.iterations, m.opt.disableflags,
             m.opt.cone, m.geom_solref, m.geom_solimp, m.geom_friction, m.geom_condim,
             m.pair_solref, m.pair_solreffriction, m.pair_solimp, m.pair_friction,
             m.dof_damping, m.jnt_stiffness, m.body_mass, m.body_ipos, m.body_inertia,
             m.body_pos, m.actuator_gainprm, m.opt.gravity)
    return b"".join(np.asarray(x, float).tobytes() for x in parts)


def settled_state(built: BuiltModel) -> np.ndarray:
    """Full physics state at rest on the plate with zero volts, (nstate,) (a copy).

    Computed once per model and kept (keyed by the model and what the rest depends on).

    The robots are let down onto their feet, each at its rest place, in a copy of the model whose
    tube and contact dampers are raised to critical, so that they come to their static
    equilibrium (the same springs and loads, so the same rest) within SETTLE_TIME; the
    velocities are then zeroed. With the light damping of the real materials (Q_m 75,
    restitution 0.97) the drop would ring for tens of milliseconds into the episode. The
    bumpers collide with nothing meanwhile (an obstacle where a robot rests does not matter).
    """
    key, fp = id(built.model), _fingerprint(built.model)
    hit = _SETTLED.get(key)
    if hit is not None and hit[0] == fp:
        return hit[1].copy()
    m = copy.copy(built.model)
    for k, slot in enumerate(built.robots):
        legs = built.address(k).leg_dofs
        joints = [m.joint(slot.prefix + n).id for n in CHANNELS]
        m.dof_damping[legs] = 2.0 * np.sqrt(m.jnt_stiffness[joints] * slot.preset.robot.tip_mass)
    for g in range(m.ngeom):
        if m.geom_solref[g, 0] < 0:  # stiffness/damping form: B = 2 sqrt(K) is critical
            m.geom_solref[g, 1] = -2.0 * math.sqrt(-m.geom_solref[g, 0])
    for p in range(m.npair):  # the feet's contacts (their friction rows already stick at once)
        if m.pair_solref[p, 0] < 0:
            m.pair_solref[p, 1] = -2.0 * math.sqrt(-m.pair_solref[p, 0])
    m.geom_contype &= ~BUMPER_GROUP
    m.geom_conaffinity &= ~BUMPER_GROUP
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    nstep = int(round(SETTLE_TIME / m.opt.timestep))
    state0 = np.empty(mujoco.mj_stateSize(m, _FULL))
    mujoco.mj_getState(m, d, state0, _FULL)
    states, _ = mj_rollout.rollout(m, d, state0[None], np.zeros((1, nstep, m.nu)))
    state = states[0, -1].copy()
    state[0] = 0.0  # the episode clock starts when the drive does
    state[1 + m.nq:1 + m.nq + m.nv] = 0.0
    _SETTLED[key] = (fp, state)
    return state.copy()


def place(built: BuiltModel, state: np.ndarray, poses: Sequence[float] | np.ndarray
          ) -> np.ndarray:
    """The settled ``state`` with each robot moved rigidly on the plate to its pose.

    Args:
        built: the model.
        state: a settled state (:func:`settled_state`).
        poses: [x, y, theta] for a model of one robot, or one pose per robot, (nrobot, 3):
            robot k at rest at its ``rest_xy`` goes to pose k.
    """
    out = state.copy()
    poses = np.asarray(poses, float).reshape(len(built.robots), 3)
    for k, slot in enumerate(built.robots):
        if not np.all(np.isfinite(poses[k])):
            raise UserError(f"start pose {poses[k].tolist()!r} is not finite")
        qadr = 1 + built.address(k).root
        x, y, th = (float(v) for v in poses[k])
        rot = quat_from_yaw(th)
        pos = out[qadr:qadr + 3].copy()
        pos[:2] -= slot.rest_xy
        c, s = math.cos(th), math.sin(th)
        out[qadr:qadr + 3] = [c * pos[0] - s * pos[1] + x, s * pos[0] + c * pos[1] + y, pos[2]]
        q = np.empty(4)
        mujoco.mju_mulQuat(q, rot, out[qadr + 3:qadr + 7])
        out[qadr + 3:qadr + 7] = q
    return out
