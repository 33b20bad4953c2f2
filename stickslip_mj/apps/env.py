"""Gymnasium environment: steer the robot on the physics (or its surrogate), a period a step.

Importing this module registers ``StickSlip/Navigate-v0``, so that
``gymnasium.make("StickSlip/Navigate-v0", scenario="paper_sim")`` works (or, without the import,
``gymnasium.make("stickslip_mj.apps.env:StickSlip/Navigate-v0")``). Each :meth:`NavigateEnv.step`
is one period of the closed loop stepped by :class:`stickslip_mj.closed_loop.loop.ClosedLoop`,
the same code that :func:`~stickslip_mj.closed_loop.loop.run_closed_loop` drives with the
controllers: the waveforms and the physics run in C (``mujoco.batch``), never in a Python loop
of ``mj_step``. With ``model="surrogate"`` the same environment steps the kinematic model with
the physics-measured e(u) instead (stickslip_mj.apps.env_surrogate.SurrogateLoop), thousands of
times faster a step. Spaces, reward, termination, cost and where the tiers agree: docs/env.md.

gymnasium is an optional dependency (``pip install 'stickslip_mj[rl]'``); the rest of the
package imports without it.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
from pathlib import Path
from typing import Any

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:
    raise ImportError("stickslip_mj.apps.env needs gymnasium, which is not installed: "
                      "pip install 'stickslip_mj[rl]'") from None

from controllers import REACH_DISTANCE, ScenarioError, wrap_angle
from stickslip_mj.apps.env_surrogate import SurrogateLoop
from stickslip_mj.closed_loop.episodes import (
    checked_navigation,
    drive_map,
    make_controllers,
    make_sensing,
    physics_parts,
)
from stickslip_mj.closed_loop.loop import ClosedLoop, ControlInstant, Sensing
from stickslip_mj.closed_loop.scenario import PhysicsScenario, load_scenario
from stickslip_mj.core.errors import SimulationError, UserError
from stickslip_mj.core.sweep import MAX_THREADS
from stickslip_mj.maps.calibration import F_HIGH
from stickslip_mj.physics.drive import AXIS_ORDER, Axis, AxisCommand, flyback_time
from stickslip_mj.render.renderer import MAX_SIZE

ENV_ID = "StickSlip/Navigate-v0"
MODELS = ("physics", "surrogate")
ACTIONS = ("velocity", "drive")
SENSING = ("true", "camera")
START_OPTIONS = ("random", "scenario")
# The reward counts progress towards the goal in millimetres.
PROGRESS_UNIT = 1e-3  # m


class NavigateEnv(gymnasium.Env):
    """Navigate the stick-slip robot to the scenario's goal on the physics (or its surrogate).

    Args:
        model: ``"physics"``: MuJoCo, a period of the closed loop a step; ``"surrogate"``: the
            kinematic model with the preset's physics-measured e(u)
            (stickslip_mj.apps.env_surrogate;
            ``action="velocity"``, ``sensing="true"`` and no rendering), the same spaces, reward,
            termination and reset.
        scenario: a scenario file or the name of a shipped one (``paper_sim``), or a loaded
            :class:`~stickslip_mj.closed_loop.scenario.PhysicsScenario`.
        action: ``"velocity"``: a body velocity in [-1, 1]^3 scaled by u_max (the favoured
            law's limits, from the calibration) and sent through the inverse map;
            ``"drive"``: per axis (x, y, theta) a signed sawtooth frequency in [-1, 1]
            (x F_HIGH = 1200 Hz, the sign the direction) and an amplitude in [-1, 1]
            (-1: 0 V, 1: the rated voltage), shape (6,), frequencies first.
        sensing: ``"true"``: the true pose; ``"camera"``: the scenario's [camera] and
            [estimator] (the robot is held at reset until the first frame, or the filter, is
            there).
        velocity: add the last velocity of the observed pose, (3,), to the observation.
        render_mode: None or ``"rgb_array"`` (EGL, the top view of the workspace).
        t_end: episode length, s (default the scenario's [physics] t_end); truncation.
        preset: robot preset (default the scenario's).
        collision_penalty: subtracted from the reward of the step whose period touched
            (default the workspace diameter in mm: the most progress an episode can earn).
        width, height: rendered image size, px.
        nthread: threads of the physics batch.

    Raises:
        UserError: an unknown option, a scenario that cannot be used, ``sensing="camera"``
            with a scenario that has no camera, ``action="drive"`` with an estimator
            (which needs the requested velocity), or an option the surrogate does not model.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100.0}

    def __init__(self, scenario: str | Path | PhysicsScenario = "paper_sim", *,
                 model: str = "physics",
                 action: str = "velocity", sensing: str = "true", velocity: bool = False,
                 render_mode: str | None = None, t_end: float | None = None,
                 preset: str | None = None, collision_penalty: float | None = None,
                 width: int = 480, height: int = 480, nthread: int = 1):
        _choice("model", model, MODELS)
        _choice("action", action, ACTIONS)
        _choice("sensing", sensing, SENSING)
        _flag("velocity", velocity)
        for name, value in (("width", width), ("height", height)):
            _whole(name, value, 1, MAX_SIZE, "px")
        _whole("nthread", nthread, 0, MAX_THREADS, "(0: all cores)")
        for name, value in (("t_end", t_end), ("collision_penalty", collision_penalty)):
            if value is not None and not _real(value):
                raise UserError(f"{name} = {value!r} is not accepted; give a real number or "
                                f"None")
        if preset is not None and not isinstance(preset, str):
            raise UserError(f"preset = {preset!r} is not accepted; give a preset's name or None")
        if not isinstance(scenario, str | Path | PhysicsScenario):
            raise UserError(f"scenario = {scenario!r} is not accepted; give a scenario's name, "
                            f"file or PhysicsScenario")
        if render_mode is not None:
            _choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        try:
            sc = scenario if isinstance(scenario, PhysicsScenario) else load_scenario(scenario)
        except ScenarioError as exc:
            raise UserError(str(exc)) from None
        if sensing == "camera" and sc.camera.kind == "none":
            raise UserError(f"sensing='camera' needs a scenario with a [camera] table; "
                            f"{sc.name!r} has none (try paper_experiment, or sensing='true')")
        if action == "drive" and sensing == "camera" and sc.estimator.kind != "none":
            raise UserError("action='drive' gives the [estimator] no requested velocity to "
                            "predict with; use action='velocity', sensing='true', or a "
                            "scenario whose estimator kind is 'none'")
        if t_end is not None and not (math.isfinite(t_end)
                                      and t_end >= sc.physics.control_period):
            raise UserError(f"t_end = {t_end!r} s is not accepted; give a finite value of at "
                            f"least one control period, {sc.physics.control_period:g} s")
        if model == "surrogate":
            _surrogate_options(action, sensing, render_mode)
        checked_navigation(sc)  # a k with spurious minima is refused before the model is built
        self.model = model
        self.scenario = sc
        self.action = action
        self.sensing = sensing
        self.velocity = bool(velocity)
        self.render_mode = render_mode
        self.size = (int(width), int(height))
        self.parts = physics_parts(sc, preset=preset, t_end=t_end)
        settings = self.parts.setup.settings
        self.control_period = settings.control_period
        self.u_max = np.asarray(self.parts.setup.u_max, float)
        drive = drive_map(None, sc, self.parts.built, self.parts.inverse)
        if model == "surrogate":
            if drive is not self.parts.inverse:
                raise UserError(f"model='surrogate' models [physics] drive = 'superpose' (the "
                                f"drive its error maps were measured with); {sc.name!r} drives "
                                f"with {sc.physics.drive!r}: use model='physics'")
            self.loop = SurrogateLoop(self.parts.built, self.parts.inverse, world=sc.world,
                                      settings=settings)
        else:
            self.loop = ClosedLoop([self.parts.built], [drive], world=sc.world,
                                   goal=sc.goal, settings=settings, nthread=nthread,
                                   record=False)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.control_period}
        ws = sc.world.workspace
        self.center = np.array([*ws.center, 0.0], float)
        r, pi = float(ws.radius), math.pi
        high = [r, r, pi, r, r, pi]
        if self.velocity:  # bounds a workspace-frame velocity held for one period can reach
            high += [2 * r / self.control_period, 2 * r / self.control_period,
                     pi / self.control_period]
        high = np.array(high)
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3 if action == "velocity" else 6,),
                                       dtype=np.float64)
        self.goal = np.asarray(sc.goal, float)
        self._goal_obs = _wrap_pose(self.goal - self.center)
        penalty = 2 * r / PROGRESS_UNIT if collision_penalty is None else collision_penalty
        if not (math.isfinite(penalty) and penalty >= 0):
            raise UserError(f"collision_penalty = {collision_penalty!r} is not accepted; give a "
                            f"finite value >= 0")
        self.collision_penalty = float(penalty)
        self._renderer = None
        self._ended = True
        self._distance = math.nan
        self._observed = np.zeros(3)

    # -- Gymnasium API --------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict]:
        """Start an episode.

        Args:
            seed: seeds the start draw and the camera noise.
            options: ``{"start": "random"}`` (default: a uniform free position and heading),
                ``{"start": "scenario"}`` (the scenario's start) or ``{"start": [x, y, theta]}``.

        Returns:
            The observation and the info dict.

        Raises:
            UserError: a seed that is not a whole number >= 0 (or None), an unknown option or a
                start that is not free.
        """
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)
                                 or seed < 0):
            raise UserError(f"seed = {seed!r} is not accepted; give a whole number >= 0 or None")
        super().reset(seed=None if seed is None else int(seed))
        options = dict(options or {})
        unknown = sorted(set(options) - {"start"})
        if unknown:
            raise UserError(f"unknown reset option(s) {', '.join(map(repr, unknown))}; "
                            f"accepted: 'start'")
        start = self._start(options.get("start", "random"))
        now = self.loop.reset(start, sensing=[self._new_sensing()])
        while not now.ready[0]:  # the robot waits for its camera, as in the loop
            if self.loop.done:
                raise SimulationError("no camera frame before t_end: the episode cannot start")
            now = self.loop.step_period(np.zeros((1, 3)))
        self._observed = self._observed_pose(now)
        self._distance = self._true_distance(now)
        self._ended = False
        return self._observation(now, np.zeros(3)), self._info(now, False, None)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Hold ``action`` for one control period.

        Returns:
            Observation, reward, terminated (within REACH_DISTANCE = 100 um of the goal, or
            the bumper touched), truncated (t_end reached), info.

        Raises:
            UserError: an action of the wrong size or not finite, or a step after the end.
        """
        if self._ended:
            raise UserError("the episode has ended (or was never started): call reset()")
        raw = np.asarray(action)
        if raw.dtype.kind not in "iuf":  # complex, text, objects, booleans
            raise UserError(f"action must be {self.action_space.shape[0]} finite real numbers "
                            f"in [-1, 1], got dtype {raw.dtype}")
        a = raw.astype(float).reshape(-1)
        if a.shape != self.action_space.shape or not np.isfinite(a).all():
            raise UserError(f"action must be {self.action_space.shape[0]} finite numbers in "
                            f"[-1, 1], got {np.asarray(action).tolist()!r}")
        a = np.clip(a, -1.0, 1.0)
        if self.action == "velocity":
            u = a * self.u_max
            now = self.loop.step_period(u[None])
        else:
            u = None
            now = self.loop.step_period(commands=[self.drive_commands(a)])
        observed = self._observed_pose(now)
        moved = observed - self._observed
        moved[2] = _wrap(moved[2])
        self._observed = observed
        distance = self._true_distance(now)
        collided = bool(now.collided[0])
        reward = (self._distance - distance) / PROGRESS_UNIT
        if collided:
            reward -= self.collision_penalty
        self._distance = distance
        terminated = collided or distance <= REACH_DISTANCE
        truncated = not terminated and self.loop.done
        self._ended = terminated or truncated
        obs = self._observation(now, moved / self.control_period)
        return obs, float(reward), terminated, truncated, self._info(now, collided, u)

    def render(self) -> np.ndarray | None:
        """The top view of the workspace now, (height, width, 3) uint8; None without render_mode.

        Raises:
            EGLUnavailableError: EGL cannot create an OpenGL context here.
        """
        if self.render_mode is None or self.loop.now is None:
            return None
        if self._renderer is None:
            from stickslip_mj.closed_loop.camera import workspace_view
            from stickslip_mj.render.renderer import Renderer

            built = self.parts.built  # the renderer changes lights: it gets its own copy
            own = dataclasses.replace(built, model=copy.deepcopy(built.model))
            ws = self.scenario.world.workspace
            w, h = self.size
            self._renderer = Renderer(None, view=workspace_view(tuple(ws.center), ws.radius,
                                                                width=w, height=h),
                                      width=w, height=h, built=own)
        return self._renderer.render_state(self.loop.now.qpos[0])

    def close(self) -> None:
        """Free the renderer and the camera (GL resources); closing twice is allowed."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._close_camera()

    # -- parts ----------------------------------------------------------------------------------

    def drive_commands(self, action: np.ndarray) -> dict[Axis, AxisCommand]:
        """Axis commands of a ``"drive"`` action (6,) in [-1, 1] (see the class).

        Per axis the frequency |a_j| x F_HIGH, at most what the flyback allows at the
        amplitude (``max_flyback_fraction`` of the period), direction the sign of a_j;
        amplitude (a_{3+j} + 1) / 2 x the rated voltage.
        """
        preset = self.parts.built.preset
        rated, amp = preset.robot.tube.rated_voltage, preset.amplifier
        out = {}
        for j, axis in enumerate(AXIS_ORDER):
            amplitude = 0.5 * (float(action[3 + j]) + 1.0) * rated
            frequency = abs(float(action[j])) * F_HIGH
            if amplitude > 0:
                frequency = min(frequency,
                                amp.max_flyback_fraction / flyback_time(amplitude, amp))
            out[axis] = AxisCommand.stepping(frequency, amplitude, 1 if action[j] >= 0 else -1)
        return out

    def _start(self, option: object) -> np.ndarray:
        world = self.scenario.world
        if isinstance(option, str):
            if option not in START_OPTIONS:
                raise UserError(f"reset option 'start' {option!r} is not accepted; accepted: "
                                f"{', '.join(map(repr, START_OPTIONS))} or [x, y, theta]")
            if option == "scenario":
                return np.asarray(self.scenario.start, float)
            # The bumper is the platform's disc; where it is wider than the world's robot
            # disc, the start keeps the difference from everything.
            margin = max(0.0, self.parts.built.preset.robot.platform_radius
                         - world.robot_radius)
            while True:
                xy = world.sample_free(self.np_random, 1, margin=margin)[0]
                if math.hypot(*(xy - self.goal[:2])) > REACH_DISTANCE:
                    break
            return np.array([xy[0], xy[1], self.np_random.uniform(-math.pi, math.pi)])
        try:
            return world.check_pose(option, "reset option 'start'")
        except ScenarioError as exc:
            raise UserError(str(exc)) from None

    def _new_sensing(self) -> Sensing:
        """The true pose, or a fresh camera and filter seeded from the episode's generator."""
        self._close_camera()
        if self.sensing == "true":
            return Sensing()
        seed = int(self.np_random.integers(2**31))
        # The episode ends by the environment's rule, not the scenario's stop rule.
        return dataclasses.replace(make_sensing(self.scenario, self.parts.built, seed),
                                   stop_distance=0.0)

    def _close_camera(self) -> None:
        for s in self.loop.sensing:
            close = getattr(s.camera, "close", None)  # a rendered camera holds a GL context
            if close is not None:
                close()
        self.loop.sensing = [Sensing()]

    def _observed_pose(self, now: ControlInstant) -> np.ndarray:
        return np.clip(_wrap_pose(now.used[0] - self.center), self.observation_space.low[:3],
                       self.observation_space.high[:3])

    def _true_distance(self, now: ControlInstant) -> float:
        return float(np.hypot(*(now.pose[0, :2] - self.goal[:2])))

    def _observation(self, now: ControlInstant, velocity: np.ndarray) -> np.ndarray:
        parts = [self._observed, self._goal_obs]
        if self.velocity:
            parts.append(np.clip(velocity, self.observation_space.low[6:],
                                 self.observation_space.high[6:]))
        return np.concatenate(parts)

    def _info(self, now: ControlInstant, collided: bool, u: np.ndarray | None) -> dict:
        info = dict(t=now.t, pose=now.pose[0].copy(), distance=self._distance,
                    collided=collided)
        if u is not None:
            info["u"] = u
        return info


class ControllerPolicy:
    """A controller of the physics episodes (``favoured`` or ``whole-space``) as a policy.

    The law is set up as ``stickslip navigate --model physics`` sets it up (u_max, ``a`` and
    the hysteresis; stickslip_mj.closed_loop.episodes.make_controllers); the policy returns
    its request divided by the environment's u_max. It keeps the axis it chose last (the
    favoured law's hysteresis): call :meth:`reset` with the environment.

    Args:
        env: a ``NavigateEnv`` with ``action="velocity"`` (or a wrapper of one), either model.
        kind: the controller.
        params: fields of the law to set instead (e.g. ``{"a": 2.0, "hysteresis": 1.2}``, the
            favoured law's saturation constant, 1/m, and hysteresis), checked by the law.

    Raises:
        UserError: an unknown kind, field or value, or a ``"drive"`` environment.
    """

    def __init__(self, env: gymnasium.Env, kind: str = "favoured", *,
                 params: dict[str, Any] | None = None):
        base = env.unwrapped
        if not isinstance(base, NavigateEnv) or base.action != "velocity":
            raise UserError("a controller policy needs a NavigateEnv with action='velocity'")
        from controllers import CONTROLLERS

        _choice("controller", kind, CONTROLLERS)
        try:
            (self.controller,) = make_controllers(base.scenario, (kind,), base.u_max,
                                                  base.control_period, built=base.parts.built)
            params = dict(params or {})
            names = {f.name for f in dataclasses.fields(self.controller) if f.init}
            names -= {"nav", "u_max"}  # the scenario's and the environment's
            if set(params) - names:
                raise UserError(f"params {', '.join(map(repr, sorted(set(params) - names)))} "
                                f"not accepted; the {kind} law's: {', '.join(sorted(names))}")
            self.controller = dataclasses.replace(self.controller, **params)
        except (ScenarioError, TypeError, ValueError) as exc:
            raise UserError(f"{kind} law: {exc}") from None
        self.u_max = base.u_max
        self.center = base.center
        self.previous = -1

    def reset(self) -> None:
        """Forget the last axis (a new episode)."""
        self.previous = -1

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The action for an observation, (3,) in [-1, 1]."""
        pose = np.asarray(observation, float)[:3] + self.center
        u, j = self.controller.commands(pose[None], np.array([self.previous]))
        self.previous = int(j[0])
        return u[0] / self.u_max


def _real(value: object) -> bool:
    """A real number (int, float, numpy's), never a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def _whole(what: str, value: object, low: int, high: int, unit: str) -> None:
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)
    if not ok or not low <= int(value) <= high:
        raise UserError(f"{what} = {value!r} is not accepted; give an integer from {low} to "
                        f"{high} {unit}")


def _flag(what: str, value: object) -> None:
    if not isinstance(value, bool | np.bool_):
        raise UserError(f"{what} = {value!r} is not accepted; give True or False")


def _surrogate_options(action: str, sensing: str, render_mode: str | None) -> None:
    """Refuse what the surrogate does not model, in one line naming it."""
    for name, value, needed, why in (
            ("action", action, "velocity", "its e(u) is of requested velocities"),
            ("sensing", sensing, "true", "it has no camera"),
            ("render_mode", render_mode, None, "it has no scene to render")):
        if value != needed:
            raise UserError(f"model='surrogate' takes {name}={needed!r} only ({why}), got "
                            f"{value!r}; use model='physics'")


def _choice(what: str, value: object, accepted: tuple[str, ...]) -> None:
    if not isinstance(value, str) or value not in accepted:
        raise UserError(f"{what} {value!r} is not accepted; accepted: {', '.join(accepted)}")


def _wrap(angle: float) -> float:
    """An angle in [-pi, pi] as it is (bit for bit), others wrapped."""
    return float(angle) if -math.pi <= angle <= math.pi else float(wrap_angle(angle))


def _wrap_pose(pose: np.ndarray) -> np.ndarray:
    out = np.array(pose, float)
    out[2] = _wrap(out[2])
    return out


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="stickslip_mj.apps.env:NavigateEnv")
