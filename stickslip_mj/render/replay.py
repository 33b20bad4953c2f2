"""Replaying recorded trajectories into a model: the model, a sample's state, a time's sample.

The team check, the model rebuilt from the meta, the state of a recorded sample, and the sample
shown at a frame's time.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.model import CHANNELS, BuiltModel, build_model
from stickslip_mj.physics.trajectory import Trajectory
from stickslip_mj.physics.world_scene import build_team_model
from stickslip_mj.render.framing import as_list

LED_SITES = tuple(f"led{i}" for i in range(4))

# What every robot's file of one team run shares (closed_loop.team writes them): the run's
# identity, its law, scenario, clock and kind.
TEAM_KEYS = ("run", "controller", "scenario", "kind", "timestep", "record_every",
             "control_period")


def check_team(trajs: Sequence[Trajectory]) -> None:
    """Refuse trajectories that are not the robots of one team run, in order.

    Raises:
        UserError: a robot index (``meta['robot']``, ``meta['robots']``) out of place (one
            robot's file of a team given alone), sample times that differ, or files of another
            run (``TEAM_KEYS`` that differ).
    """
    n = len(trajs)
    for k, tr in enumerate(trajs):
        if tr.meta.get("robots") is not None and n == 1:
            raise UserError(f"the trajectory is robot {tr.meta.get('robot')!r} of a run of "
                            f"{tr.meta['robots']} robots; give every robot's file of that run, "
                            f"in robot order")
        if n == 1:
            return
        if tr.meta.get("robot") != k or tr.meta.get("robots") != n:
            raise UserError(f"trajectory {k + 1} of {n} is not robot {k} of a run of {n} robots "
                            f"(its meta says robot {tr.meta.get('robot')!r} of "
                            f"{tr.meta.get('robots')!r}); give every robot's file of one run, "
                            f"in robot order")
        if len(tr.t) != len(trajs[0].t) or not np.array_equal(tr.t, trajs[0].t):
            raise UserError(f"trajectory {k + 1} of {n} has other sample times than the first; "
                            f"give the files of one run")
        for key in TEAM_KEYS:
            mine, first = tr.meta.get(key), trajs[0].meta.get(key)
            if mine != first:
                raise UserError(f"trajectory {k + 1} of {n} is from another run than the first "
                                f"(its meta {key} is {str(mine)[:40]!r}, the first's "
                                f"{str(first)[:40]!r}); give the files of one run")


def replay_model(traj: Trajectory | Sequence[Trajectory]) -> tuple[BuiltModel, bool]:
    """Rebuild the model named by ``meta['preset']`` (the team's scene for several robots).

    Returns:
        The model and whether every ``meta['model_hash']`` matches the current model files.

    Raises:
        UserError: no preset in a meta, an unknown preset, or trajectories that are not one
            team run (:func:`check_team`).
    """
    trajs = as_list(traj)
    presets = [t.meta.get("preset") for t in trajs]
    if not all(isinstance(p, str) for p in presets):
        raise UserError("trajectory meta has no 'preset'; cannot rebuild the model to replay into")
    check_team(trajs)
    if len(trajs) == 1:
        built = build_model(presets[0])
    else:
        built = build_team_model(presets, None)
    return built, all(t.meta.get("model_hash") == built.model_hash for t in trajs)


def sample_qpos(built: BuiltModel, traj: Trajectory | Sequence[Trajectory], index: int
                ) -> np.ndarray:
    """The qpos (nq,) of sample ``index`` of ``traj`` (one trajectory per robot of ``built``).

    Each platform's free joint from its pose, height and quaternion, its legs from its
    deflections; any other coordinate at the model's ``qpos0``.
    """
    q = built.model.qpos0.copy()
    for k, tr in enumerate(as_list(traj)):
        adr = built.address(k)
        q[adr.root:adr.root + 3] = (*tr.pose[index, :2], tr.height[index])
        q[adr.root + 3:adr.root + 7] = tr.quat[index]
        q[adr.legs] = tr.leg_deflection[index, :len(CHANNELS)]
    return q


def set_qpos(built: BuiltModel, data: mujoco.MjData, qpos: np.ndarray) -> None:
    """Put a state ``qpos`` (nq,) into ``data`` and compute the kinematics (what is drawn).

    Raises:
        UserError: qpos is not the model's (nq,) vector.
    """
    q = np.asarray(qpos, float)
    if q.shape != (built.model.nq,):
        raise UserError(f"qpos must have the model's {built.model.nq} coordinates, got shape "
                        f"{q.shape}")
    data.qpos[:] = q
    mujoco.mj_kinematics(built.model, data)
    mujoco.mj_camlight(built.model, data)


def set_state(built: BuiltModel, data: mujoco.MjData, traj: Trajectory, index: int) -> None:
    """Put sample ``index`` of ``traj`` into ``data`` and compute the kinematics."""
    set_qpos(built, data, sample_qpos(built, traj, index))


def led_positions(built: BuiltModel, traj: Trajectory, index: int) -> np.ndarray:
    """World positions of the four LED sites at sample ``index``, (4, 3), m."""
    data = mujoco.MjData(built.model)
    set_state(built, data, traj, index)
    return np.array([data.site(n).xpos for n in LED_SITES])


def nearest_samples(traj: Trajectory, times: np.ndarray) -> np.ndarray:
    """Index of the recorded sample at or before each time (clipped to the record), (n,)."""
    idx = np.searchsorted(traj.t, np.asarray(times, float) + 1e-12, side="right") - 1
    return np.clip(idx, 0, len(traj) - 1)
