"""Steady-motion measurements as sweep tasks: picklable specs and a per-process model cache.

A :class:`MeasureTask` names a model by its preset (a frozen dataclass: name, build seed and
imperfections, numerics) and the hash of the model files, and holds a few drives' axis commands
and the measurement timing; it never holds an MjModel. Wherever it runs (a local thread, a Dask
worker), :func:`run_measure_task` builds the model once per process (:func:`cached_model`) and
measures the drives with :func:`stickslip_mj.maps.measure.measure`. :func:`swept_measure` gives a
drop-in for ``measure`` that splits the drives into tasks of :data:`RUNS_PER_TASK` and runs them
through a :class:`stickslip_mj.core.sweep.Sweeper`: every run is independent, so the result is the
same bits as one ``measure`` call (tests/core/test_sweep.py checks it).
"""

from __future__ import annotations

import dataclasses
import os
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.maps.measure import Measured, Timing, measure
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import SCENE_XML, BuiltModel, build_model
from stickslip_mj.physics.params import Preset

if TYPE_CHECKING:
    from stickslip_mj.core.sweep import Sweeper

RUNS_PER_TASK = 4
"""Drives per task: about 2.5 s of one core at the default timing, so the few milliseconds a
Dask task costs are lost in it, and a 7 x 7 map still makes 22 tasks to spread."""

_CACHE_SIZE = 8
_MODELS: dict[ModelSpec, BuiltModel] = {}
_LOCK = threading.Lock()


@dataclass(frozen=True)
class ModelSpec:
    """Which model a task runs on, in a form that travels to another process.

    Attributes:
        preset: the preset (robot, build seed and imperfections, amplifier, numerics).
        model_hash: sha256 of the model files it was built from (a worker with other files
            refuses the task).
        scene: the scene XML (the shipped scene unless a model was built from another).
    """

    preset: Preset
    model_hash: str
    scene: str = str(SCENE_XML)

    @classmethod
    def of(cls, built: BuiltModel) -> ModelSpec:
        """The spec of a built model; this process's cache keeps ``built`` for it."""
        spec = cls(built.preset, built.model_hash, str(built.scene))
        with _LOCK:
            _remember(spec, built)
        return spec


def _remember(spec: ModelSpec, built: BuiltModel) -> None:
    _MODELS.pop(spec, None)
    _MODELS[spec] = built
    while len(_MODELS) > _CACHE_SIZE:
        _MODELS.pop(next(iter(_MODELS)))


def cached_model(spec: ModelSpec) -> BuiltModel:
    """The model of ``spec``, built once per process and kept (the last few).

    Raises:
        UserError: the model files here hash differently from those the spec was made from.
    """
    with _LOCK:
        hit = _MODELS.get(spec)
        if hit is None:
            import pathlib

            hit = build_model(spec.preset, scene=pathlib.Path(spec.scene))
            if hit.model_hash != spec.model_hash:
                raise UserError(f"the model files at {spec.scene} on this machine "
                                f"({hit.model_hash[:12]}) are not those of the sweep "
                                f"({spec.model_hash[:12]}); install the same stickslip_mj "
                                f"on every worker")
        _remember(spec, hit)
        return hit


Drive = tuple[tuple[Axis, AxisCommand], ...]


@dataclass(frozen=True)
class MeasureTask:
    """A few steady-motion measurements on one model.

    Attributes:
        model: the model.
        drives: each drive's axis commands as (axis, command) pairs, in their order.
        timing: the measurement timing.
    """

    model: ModelSpec
    drives: tuple[Drive, ...]
    timing: Timing


def run_measure_task(task: MeasureTask, *, nthread: int = 1,
                     progress: Callable[[float], None] | None = None) -> Measured:
    """Measure a task's drives (the sweep layer's task function).

    Args:
        task: the task.
        nthread: rollout threads.
        progress: called with the share done.

    Returns:
        The drives' steady motion, one row per drive.
    """
    built = cached_model(task.model)
    return measure(built, [dict(d) for d in task.drives], timing=task.timing, nthread=nthread,
                   progress=progress)


def measure_tasks(built: BuiltModel, commands: Sequence[Mapping[Axis, AxisCommand]],
                  timing: Timing, runs_per_task: int = RUNS_PER_TASK) -> list[MeasureTask]:
    """The drives split into tasks of ``runs_per_task``, in order."""
    spec = ModelSpec.of(built)
    drives = [tuple(c.items()) for c in commands]
    return [MeasureTask(spec, tuple(drives[i:i + runs_per_task]), timing)
            for i in range(0, len(drives), runs_per_task)]


def join(parts: Sequence[Measured]) -> Measured:
    """Measurements of consecutive batches as one, rows in order."""
    if not parts:
        return Measured(np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0),
                        np.empty((0, 3)))
    return Measured(*(np.concatenate([getattr(p, f.name) for p in parts])
                      for f in dataclasses.fields(Measured)))


def swept_measure(sweeper: Sweeper, *, resume: str | os.PathLike | None = None,
                  settings: Mapping[str, Any] | None = None,
                  runs_per_task: int = RUNS_PER_TASK) -> Callable[..., Measured]:
    """A stand-in for :func:`~stickslip_mj.maps.measure.measure` that runs through a sweeper.

    Args:
        sweeper: where the tasks run.
        resume: a folder that keeps the finished tasks (see
        :class:`stickslip_mj.core.sweep.Sweeper`).
        settings: the settings in words, recorded in ``resume``.
        runs_per_task: drives per task.

    Returns:
        ``measurer(built, commands, *, timing, nthread, progress) -> Measured``, with
        ``measure``'s arguments (one model for all drives; ``nthread`` is the sweeper's).
    """
    if int(runs_per_task) != runs_per_task or runs_per_task < 1:
        raise UserError(f"runs per task {runs_per_task!r} is not accepted; give an integer >= 1")

    def measurer(built: BuiltModel, commands: Sequence[Mapping[Axis, AxisCommand]], *,
                 timing: Timing | None = None, nthread: int = 0,  # noqa: ARG001 - its API
                 progress: Callable[[float], None] | None = None) -> Measured:
        if not isinstance(built, BuiltModel):
            raise TypeError("a swept measurement runs all its drives on one model")
        tasks = measure_tasks(built, commands, timing or Timing(), int(runs_per_task))
        return join(sweeper.run(run_measure_task, tasks, progress=progress, resume=resume,
                                result_type=Measured, settings=settings))

    return measurer
