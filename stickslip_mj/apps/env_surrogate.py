"""The environment's fast tier: the kinematic model with the physics-measured e(u), a period a step.

:class:`SurrogateLoop` stands where the physics tier's
:class:`~stickslip_mj.closed_loop.loop.ClosedLoop` stands in
:class:`stickslip_mj.apps.env.NavigateEnv`
(``model="surrogate"``), with the part of its interface the environment uses (``reset``,
``step_period``, ``done``, ``now``, ``sensing``), so that the observation, reward, termination,
spaces and reset are the environment's own code on both tiers. One period: the request u is
saturated as the physics' inverse map saturates it (``InverseMap.saturate``), the body velocity
is ``v = u + e(u)`` with e the shipped error maps' surrogate of the preset
(:class:`~stickslip_mj.maps.surrogate.SurrogateError`, evaluated through its exact table
:class:`~stickslip_mj.maps.surrogate.SurrogateTable`), and the pose advances by holding v in the
body frame for the period (``controllers.se2.se2_step_one``, the closed form of
``controllers.kinematic.simulate``'s step: exact, no integration error).

The bumper touches (``collided``) where the platform's disc, not the world's (larger) robot
disc, meets an obstacle or the wall, as the physics' contact sensor reads it; it is read at the
end of each period (the physics reads it at every timestep of the period: a path that only grazes
an obstacle within a period, at most 0.3 mm of motion at u_max, can be missed).

What the tier leaves out, and docs/env.md measures: the start-up transient after a change of
axis, the settling of the feet at reset, and everything that is not a steady velocity.
"""

from __future__ import annotations

import math

import numpy as np

from controllers import SphereWorld
from controllers.se2 import se2_step_one
from stickslip_mj.closed_loop.loop import ControlInstant, LoopSettings, Sensing
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.surrogate import SurrogateError, SurrogateTable
from stickslip_mj.physics.model import BuiltModel

_NO_MEASUREMENT = np.full((1, 3), np.nan)
_ACTIVE = np.ones(1, bool)


class SurrogateLoop:
    """One robot on the kinematic model with the measured e(u), a control period at a time.

    Args:
        built: the robot's model (its shipped error maps, checked against it, and its bumper).
        inverse: the inverse map whose saturation the requests go through.
        world: the sphere world (for the bumper's clearance).
        settings: the loop timing (the control period and t_end).

    Raises:
        UserError: no shipped error map for the preset, or one measured on another model.
    """

    def __init__(self, built: BuiltModel, inverse: InverseMap, *, world: SphereWorld,
                 settings: LoopSettings):
        self.surrogate = SurrogateError.for_model(built)
        self.table = SurrogateTable(self.surrogate, inverse.u_limits)
        self.inverse = inverse
        self.world = world
        self.settings = settings
        self.periods = settings.periods
        # The world's clearance is of its robot disc; the bumper is the platform's.
        self.bumper_offset = float(world.robot_radius - built.preset.robot.platform_radius)
        self.sensing = [Sensing()]
        self.now: ControlInstant | None = None

    @property
    def done(self) -> bool:
        """Whether the current instant is the last one (t_end reached)."""
        return self.now is not None and self.now.period >= self.periods

    def reset(self, start: np.ndarray, sensing: list[Sensing] | None = None) -> ControlInstant:
        """The robot at its start; the instant at t = 0 (``sensing`` is the true pose only)."""
        if sensing is not None:
            self.sensing = list(sensing)
        pose = np.asarray(start, float).reshape(3).copy()
        pose[2] = math.remainder(pose[2], 2 * math.pi)
        self.now = self._instant(0, pose, False)
        return self.now

    def velocity(self, u: np.ndarray) -> np.ndarray:
        """The body velocity performed for a request: saturated u + e(saturated u), (3,)."""
        v = self.inverse.saturate(np.asarray(u, float).reshape(3))
        return v + self.table.at(*v.tolist())

    def step_period(self, u: np.ndarray) -> ControlInstant:
        """Hold the request ``u`` ((1, 3), m/s, m/s, rad/s) for one control period."""
        if self.now is None:
            raise ValueError("reset the surrogate loop before stepping")
        if self.done:
            raise ValueError(f"the run is at its end, t_end = {self.settings.t_end:g} s")
        x, y, theta = self.now.pose[0].tolist()
        x, y, theta = se2_step_one(x, y, theta, *self.velocity(u).tolist(),
                                   self.settings.control_period)
        touched = self.world.clearance_at(x, y) + self.bumper_offset <= 0.0
        pose = np.array([x, y, math.remainder(theta, 2 * math.pi)])
        self.now = self._instant(self.now.period + 1, pose, touched)
        return self.now

    def _instant(self, period: int, pose: np.ndarray, collided: bool) -> ControlInstant:
        q = pose[None]
        return ControlInstant(period=period, t=period * self.settings.control_period, qpos=q,
                              pose=q, used=q, measured=_NO_MEASUREMENT, active=_ACTIVE,
                              collided=np.array([collided]))
