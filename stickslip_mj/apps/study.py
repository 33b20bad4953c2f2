"""Robustness study: the control laws on many as-built robots, one sweep task per robot.

Robot ``s`` is the as-built preset with its imperfections drawn from build seed ``s``
(:meth:`stickslip_mj.physics.params.Imperfections.draw`; seed 3 is the shipped as-built robot).
Its task (:func:`run_robot`) calibrates the robot's own inverse map
(:func:`stickslip_mj.maps.calibration.calibrate`), measures conditions (3)-(4) on it
(:func:`stickslip_mj.maps.errormap.measure_constraint`: u_max and c) and runs Section IV of the
scenario on the physics with every law (:func:`stickslip_mj.closed_loop.episodes.run_physics`,
u_max from the measured constraint as for the shipped robot). Nothing in a task is random but
the build, drawn from its seed, so a robot's row depends on its task spec alone and the tasks
can run anywhere :mod:`stickslip_mj.core.sweep` sends them.

:func:`run_study` gathers the rows into a :class:`StudyResult` with a summary per law (success
rate, time to 100 um, final distance) and per axis (u_max and the sum of the dimensionless c of
(4)); ``stickslip_mj.figures.study`` draws it. A robot succeeds with a law when it comes within
100 um of the goal (``controllers.REACH_DISTANCE``) and never touches an obstacle or the wall.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from controllers import CONTROLLERS, REACH_DISTANCE
from stickslip_mj.closed_loop.episodes import checked_navigation, run_physics
from stickslip_mj.closed_loop.scenario import (
    PhysicsScenario,
    load_scenario,
    scenario_file,
    scenario_from_dict,
)
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.progress import stages
from stickslip_mj.core.resume import Stored
from stickslip_mj.core.schema import SPEED_MAX, SPIN_MAX, Array, Exact, Text
from stickslip_mj.maps.calibration import DEFAULT_GRID, calibrate, calibration_runs
from stickslip_mj.maps.constraint import DEFAULT_MARGIN
from stickslip_mj.maps.errormap import DEFAULT_AXIS_POINTS, axis_runs, measure_constraint
from stickslip_mj.maps.measure import Timing
from stickslip_mj.maps.tasks import ModelSpec, cached_model
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import robot_preset
from stickslip_mj.physics.trajectory import POSITION_MAX

if TYPE_CHECKING:
    from stickslip_mj.core.sweep import Sweeper

DEFAULT_ROBOTS = 16
BASE_PRESET = "as-built"
AXES = ("x", "y", "theta")
_VELOCITY = (SPEED_MAX, SPEED_MAX, SPIN_MAX)
_UNITS = ("m/s", "m/s", "rad/s")


@dataclass(frozen=True)
class StudySettings:
    """What every robot of a study runs (one part of each task spec).

    Attributes:
        scenario: the scenario's name.
        scenario_toml: the scenario file's text (the workers need no file, and the fingerprint
            of a resume folder covers its content).
        t_end: simulated time of each Section IV episode, s.
        grid: calibration frequencies per half-direction.
        axis_points: speeds per favoured half-direction for (3)-(4).
        margin: c = (1 + margin) * the largest measured ratio.
        laws: the controller kinds, in order.
    """

    scenario: str
    scenario_toml: str
    t_end: float
    grid: int = DEFAULT_GRID
    axis_points: int = DEFAULT_AXIS_POINTS
    margin: float = DEFAULT_MARGIN
    laws: tuple[str, ...] = CONTROLLERS

    def load(self) -> PhysicsScenario:
        """The scenario, parsed from its text."""
        return scenario_from_dict(tomllib.loads(self.scenario_toml), name=self.scenario)

    def words(self) -> dict[str, Any]:
        """The settings in words (recorded in a resume folder; ``--json`` prints them)."""
        return dict(scenario=self.scenario, preset=BASE_PRESET, t_end_s=self.t_end,
                    grid=self.grid,
                    axis_points=self.axis_points, margin=self.margin, laws=list(self.laws))


def study_settings(scenario: str | os.PathLike = "paper_sim", *, t_end: float | None = None,
                   grid: int = DEFAULT_GRID, axis_points: int = DEFAULT_AXIS_POINTS,
                   margin: float = DEFAULT_MARGIN, laws: Sequence[str] = CONTROLLERS
                   ) -> StudySettings:
    """Check the study's settings and read its scenario.

    Args:
        scenario: a shipped scenario's name or a scenario file.
        t_end: episode duration, s, from one control period to the scenario's [physics] t_end
            (default that t_end).
        grid: calibration frequencies per half-direction, >= 2.
        axis_points: speeds per favoured half-direction, >= 2.
        margin: >= 0.
        laws: controller kinds (default all).

    Returns:
        The settings.

    Raises:
        UserError: a value out of range, an unknown law, or a scenario that cannot be read.
    """
    from controllers import ScenarioError

    try:
        scen = load_scenario(scenario)
        text = scenario_file(scenario).read_text(encoding="utf-8")
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    checked_navigation(scen)  # a k with spurious minima is refused before any robot is built
    phys = scen.physics
    if phys.preset != BASE_PRESET:
        raise UserError(f"[physics] preset = {phys.preset!r} does not apply to a study, which "
                        f"builds {BASE_PRESET} robots from build seeds 0..S-1; give preset = "
                        f"\"{BASE_PRESET}\" or leave it out")
    t_end = phys.t_end if t_end is None else float(t_end)
    if not (np.isfinite(t_end) and phys.control_period <= t_end <= phys.t_end):
        raise UserError(f"t_end {t_end!r} s is not accepted; give one control period "
                        f"({phys.control_period:g} s) to the scenario's [physics] t_end "
                        f"({phys.t_end:g} s)")
    for name, value in (("grid", grid), ("axis_points", axis_points)):
        if isinstance(value, bool) or int(value) != value or value < 2:
            raise UserError(f"{name} {value!r} is not accepted; give an integer >= 2")
    if not (np.isfinite(margin) and margin >= 0):
        raise UserError(f"margin {margin!r} is not accepted; give a finite value >= 0")
    bad = [k for k in laws if k not in CONTROLLERS]
    if bad or not laws:
        raise UserError(f"laws {list(laws)!r} are not accepted; give some of "
                        f"{', '.join(CONTROLLERS)}")
    return StudySettings(scen.name, text, float(t_end), int(grid), int(axis_points),
                         float(margin), tuple(laws))


@dataclass(frozen=True)
class RobotTask:
    """One robot of a study (a sweep task spec).

    Attributes:
        model: the robot's model (its preset and the model files' hash).
        settings: the study's settings.
    """

    model: ModelSpec
    settings: StudySettings

    @property
    def seed(self) -> int:
        """The build seed."""
        return int(self.model.preset.seed)


def study_tasks(seeds: Sequence[int], settings: StudySettings) -> list[RobotTask]:
    """One task per build seed, in order."""
    model_hash = build_model(BASE_PRESET).model_hash
    return [RobotTask(ModelSpec(robot_preset(s), model_hash), settings) for s in seeds]


@dataclass(frozen=True)
class RobotRow:
    """One robot's study: its calibration, (3)-(4) and the Section IV episodes.

    Attributes:
        seed: the build seed.
        laws: the controller kinds, in column order.
        u_limits: the calibrated speed limits, (3,), m/s, m/s, rad/s.
        u_max: u_max of (3)-(4), (3,), m/s, m/s, rad/s (0 where none holds).
        c_sum: sum_i c~_ij of (4) per direction j, dimensionless (< 1), (3,); NaN where none.
        exists: whether (3)-(4) hold with some u_j^max > 0, (3,).
        u_max_used: the u_max the laws ran with, (3,) (the scenario's where (3)-(4) fail).
        u_max_source: where it came from.
        time_to_100um: first time within 100 um of the goal per law, (L,), s; NaN if never.
        final_distance: distance to the goal at the end per law, (L,), m.
        min_clearance: closest approach to an obstacle or the wall per law, (L,), m.
        collided: whether each law's robot touched an obstacle or the wall, (L,).
    """

    seed: int
    laws: tuple[str, ...]
    u_limits: np.ndarray
    u_max: np.ndarray
    c_sum: np.ndarray
    exists: np.ndarray
    u_max_used: np.ndarray
    u_max_source: str
    time_to_100um: np.ndarray
    final_distance: np.ndarray
    min_clearance: np.ndarray
    collided: np.ndarray

    @classmethod
    def stored(cls, task: RobotTask) -> Stored:
        """What a kept row of ``task`` holds (resume.Resumable): its seed, laws and ranges.

        The seed and the laws are the task's; every array float64 (flags bool) of its shape;
        speeds within the physical bounds of ``fields`` (limits > 0); sum c in [0, 1] or NaN,
        NaN exactly where (3)-(4) do not hold, which is where u_max is 0 (as
        ``measure_constraint`` makes them); times from 0 to the task's t_end or NaN (never
        reached), and reached wherever the final distance is within ``REACH_DISTANCE``;
        distances and clearances within the 1 m bound of a world on the plate.
        """
        st = task.settings
        n = len(st.laws)

        def consistent(fields: dict, a: dict) -> str | None:
            for j, axis in enumerate(AXES):
                exists = bool(a["exists"][j])
                if exists != bool(np.isfinite(a["c_sum"][j])):
                    return (f"array 'c_sum' [{j}] ({axis}) = {a['c_sum'][j]:.6g}, but 'exists' "
                            f"[{j}] = {str(exists).lower()} (NaN exactly where (3)-(4) fail)")
                if exists != bool(a["u_max"][j] > 0):
                    return (f"array 'u_max' [{j}] ({axis}) = {a['u_max'][j]:.6g}, but 'exists' "
                            f"[{j}] = {str(exists).lower()}")
            for k, law in enumerate(st.laws):
                if a["final_distance"][k] <= REACH_DISTANCE and \
                        not np.isfinite(a["time_to_100um"][k]):
                    return (f"array 'final_distance' [{k}] ({law}) = "
                            f"{a['final_distance'][k]:.6g} m is within {REACH_DISTANCE:g} m, "
                            f"but 'time_to_100um' [{k}] says it was never reached")
            return None

        return Stored(
            fields=(Exact("seed", task.seed), Exact("laws", list(st.laws)),
                    Text("u_max_source")),
            arrays=(
                Array("u_limits", (3,), 0, _VELOCITY, _UNITS, dtype="float64"),
                Array("u_max", (3,), 0, _VELOCITY, _UNITS, dtype="float64"),
                Array("c_sum", (3,), 0, 1, nan_ok=True, dtype="float64"),
                Array("exists", (3,), dtype="bool"),
                Array("u_max_used", (3,), 0, _VELOCITY, _UNITS, dtype="float64"),
                Array("time_to_100um", (n,), 0, st.t_end, "s", nan_ok=True, dtype="float64"),
                Array("final_distance", (n,), 0, 2 * POSITION_MAX, "m", dtype="float64"),
                Array("min_clearance", (n,), -POSITION_MAX, POSITION_MAX, "m",
                      dtype="float64"),
                Array("collided", (n,), dtype="bool")),
            checks=(consistent,), tuples=("laws",))

    @property
    def success(self) -> np.ndarray:
        """Within 100 um of the goal at some time and no collision, per law, (L,)."""
        return np.isfinite(self.time_to_100um) & ~self.collided.astype(bool)

    def as_dict(self) -> dict:
        """JSON-ready form (NaN as None), one entry per law."""
        def num(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return dict(
            seed=self.seed, u_limits=[float(v) for v in self.u_limits],
            u_max=[float(v) for v in self.u_max], c_sum=[num(v) for v in self.c_sum],
            exists=[bool(v) for v in self.exists],
            u_max_used=[float(v) for v in self.u_max_used], u_max_source=self.u_max_source,
            laws={law: dict(time_to_100um_s=num(self.time_to_100um[k]),
                            final_distance_m=float(self.final_distance[k]),
                            min_clearance_m=float(self.min_clearance[k]),
                            collided=bool(self.collided[k]), success=bool(self.success[k]))
                  for k, law in enumerate(self.laws)})


def simulated(settings: StudySettings) -> tuple[float, float, float]:
    """Simulated seconds of a robot's three stages: calibration, (3)-(4), the episodes."""
    run = Timing().duration
    return (calibration_runs(settings.grid) * run, axis_runs(settings.axis_points) * run,
            len(settings.laws) * settings.t_end)


def run_robot(task: RobotTask, *, nthread: int = 1,
              progress: Callable[[float], None] | None = None) -> RobotRow:
    """Calibrate one robot, measure its (3)-(4) and run Section IV with every law.

    Args:
        task: the robot and the study's settings.
        nthread: rollout threads.
        progress: called with the share done.

    Returns:
        The robot's row.
    """
    st = task.settings
    built = cached_model(task.model)
    stage = stages(progress, simulated(st))
    inverse = calibrate(built, grid=st.grid, nthread=nthread, progress=stage[0])
    con = measure_constraint(built, inverse, axis_points=st.axis_points, margin=st.margin,
                             nthread=nthread, progress=stage[1])
    results = run_physics(st.load(), st.laws, preset=built.preset, t_end=st.t_end,
                          nthread=nthread, progress=stage[2], inverse=inverse, constraint=con)
    extra = results[0].extra
    t100 = [r.time_to_100um_s for r in results]
    return RobotRow(
        seed=task.seed, laws=tuple(st.laws), u_limits=np.asarray(inverse.u_limits, float),
        u_max=np.asarray(con.u_max, float), c_sum=np.nansum(con.c_scaled, axis=0)
        * np.where(con.exists, 1.0, np.nan), exists=np.asarray(con.exists, bool),
        u_max_used=np.asarray(extra["u_max"], float), u_max_source=str(extra["u_max_source"]),
        time_to_100um=np.array([np.nan if t is None else t for t in t100], float),
        final_distance=np.array([r.final_distance_m for r in results], float),
        min_clearance=np.array([r.min_clearance_m for r in results], float),
        collided=np.array([r.collided for r in results], bool))


def _spread(values: np.ndarray) -> dict[str, float | None]:
    """Median, min and max of the finite values (None when there are none)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if not v.size:
        return dict(median=None, min=None, max=None, n=0)
    return dict(median=float(np.median(v)), min=float(v.min()), max=float(v.max()),
                n=int(v.size))


@dataclass(frozen=True)
class StudyResult:
    """A study's rows, with the arrays the figure and the summary read.

    Attributes:
        settings: the study's settings.
        rows: one row per robot, in seed order.
    """

    settings: StudySettings
    rows: tuple[RobotRow, ...]

    @property
    def laws(self) -> tuple[str, ...]:
        """The controller kinds, in column order."""
        return self.settings.laws

    @property
    def seeds(self) -> np.ndarray:
        """Build seeds, (S,)."""
        return np.array([r.seed for r in self.rows], int)

    def _stack(self, name: str) -> np.ndarray:
        return np.array([getattr(r, name) for r in self.rows])

    @property
    def time_to_100um(self) -> np.ndarray:
        """First time within 100 um, (S, L), s (NaN never)."""
        return self._stack("time_to_100um").astype(float)

    @property
    def final_distance(self) -> np.ndarray:
        """Final distance to the goal, (S, L), m."""
        return self._stack("final_distance").astype(float)

    @property
    def success(self) -> np.ndarray:
        """Success per robot and law, (S, L)."""
        return self._stack("success").astype(bool)

    @property
    def u_max(self) -> np.ndarray:
        """u_max of (3)-(4), (S, 3), m/s, m/s, rad/s."""
        return self._stack("u_max").astype(float)

    @property
    def c_sum(self) -> np.ndarray:
        """Sum of the dimensionless c of (4) per direction, (S, 3) (NaN where none)."""
        return self._stack("c_sum").astype(float)

    def summary(self) -> dict:
        """Per law: success rate, time to 100 um, final distance; per axis: u_max, sum c."""
        t, d, ok = self.time_to_100um, self.final_distance, self.success
        laws = {law: dict(success_rate=float(ok[:, k].mean()) if len(self.rows) else None,
                          successes=int(ok[:, k].sum()),
                          time_to_100um_s=_spread(t[:, k]), final_distance_m=_spread(d[:, k]),
                          collisions=int(sum(bool(r.collided[k]) for r in self.rows)))
                for k, law in enumerate(self.laws)}
        axes = {a: dict(u_max=_spread(self.u_max[:, j]), c_sum=_spread(self.c_sum[:, j]),
                        exists=int(sum(bool(r.exists[j]) for r in self.rows)))
                for j, a in enumerate(AXES)}
        return dict(robots=len(self.rows), laws=laws, axes=axes)

    def table(self) -> list[dict]:
        """One flat row per robot and law (the CSV table)."""
        out = []
        for r in self.rows:
            for k, law in enumerate(r.laws):
                row = dict(seed=r.seed, law=law, success=bool(r.success[k]),
                           time_to_100um_s=float(r.time_to_100um[k]),
                           final_distance_m=float(r.final_distance[k]),
                           min_clearance_m=float(r.min_clearance[k]),
                           collided=bool(r.collided[k]))
                for j, a in enumerate(AXES):
                    row[f"u_max_{a}"] = float(r.u_max[j])
                for j, a in enumerate(AXES):
                    row[f"c_sum_{a}"] = float(r.c_sum[j])
                row["u_max_source"] = r.u_max_source
                out.append(row)
        return out

    def as_dict(self) -> dict:
        """JSON-ready: settings, per-robot rows and the summary."""
        return dict(settings=self.settings.words(), rows=[r.as_dict() for r in self.rows],
                    summary=self.summary())


def run_study(sweeper: Sweeper, seeds: Sequence[int], settings: StudySettings, *,
              progress: Callable[[float], None] | None = None,
              resume: str | os.PathLike | None = None) -> StudyResult:
    """Run every robot's task through ``sweeper`` and gather the rows.

    Args:
        sweeper: where the tasks run (stickslip_mj.core.sweep.open_sweeper).
        seeds: build seeds, distinct integers >= 0.
        settings: the study's settings (:func:`study_settings`).
        progress: called with the share done.
        resume: a folder that keeps each finished robot's row.

    Returns:
        The rows in seed order and their summary.

    Raises:
        UserError: no seeds, a repeated or negative seed, or a refused resume folder.
    """
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise UserError(f"build seeds {seeds!r} are not accepted; give distinct integers >= 0")
    tasks = study_tasks(seeds, settings)
    words: Mapping[str, Any] = dict(settings.words(), seeds=seeds)
    rows = sweeper.run(run_robot, tasks, progress=progress, resume=resume,
                       result_type=RobotRow, settings=words)
    return StudyResult(settings, tuple(rows))
