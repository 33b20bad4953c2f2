"""stickslip_mj: piezoelectric stick-slip micro-robots in MuJoCo, steered by navigation functions.

The package is grouped by stage: :mod:`stickslip_mj.physics` (parameters, MJCF through MjSpec,
sawtooth waveforms, C-speed rollouts), :mod:`stickslip_mj.maps` (steady-motion measurements,
inverse maps, error maps), :mod:`stickslip_mj.render` (EGL rendering), :mod:`stickslip_mj.figures`
and :mod:`stickslip_mj.closed_loop` (camera, estimator, closed loop). The controllers are in the
separate package ``controllers``, which imports no MuJoCo.


The names below are imported on first use (PEP 562), so that ``import stickslip_mj.cli`` is
light: the ``stickslip`` command installs its Ctrl-C handling before MuJoCo and the rest load.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# name -> the module that defines it
_EXPORTS = {
    "run_physics": "stickslip_mj.closed_loop.episodes",
    "ClosedLoop": "stickslip_mj.closed_loop.loop",
    "LoopResult": "stickslip_mj.closed_loop.loop_result",
    "LoopSettings": "stickslip_mj.closed_loop.loop",
    "run_closed_loop": "stickslip_mj.closed_loop.loop",
    "PhysicsScenario": "stickslip_mj.closed_loop.scenario",
    "load_scenario": "stickslip_mj.closed_loop.scenario",
    "SimulationError": "stickslip_mj.core.errors",
    "UserError": "stickslip_mj.core.errors",
    "InverseMap": "stickslip_mj.maps.calibration",
    "ErrorMapResult": "stickslip_mj.maps.errormap_result",
    "Measured": "stickslip_mj.maps.measure",
    "Timing": "stickslip_mj.maps.measure",
    "measure": "stickslip_mj.maps.measure",
    "Axis": "stickslip_mj.physics.drive",
    "AxisCommand": "stickslip_mj.physics.drive",
    "Drive": "stickslip_mj.physics.drive",
    "Mode": "stickslip_mj.physics.drive",
    "BuiltModel": "stickslip_mj.physics.model",
    "build_model": "stickslip_mj.physics.model",
    "Preset": "stickslip_mj.physics.params",
    "get_preset": "stickslip_mj.physics.params",
    "Runner": "stickslip_mj.physics.sim",
    "run_open_loop": "stickslip_mj.physics.sim",
    "Trajectory": "stickslip_mj.physics.trajectory",
}

if TYPE_CHECKING:
    from stickslip_mj.closed_loop.episodes import run_physics
    from stickslip_mj.closed_loop.loop import ClosedLoop, LoopSettings, run_closed_loop
    from stickslip_mj.closed_loop.loop_result import LoopResult
    from stickslip_mj.closed_loop.scenario import PhysicsScenario, load_scenario
    from stickslip_mj.core.errors import SimulationError, UserError
    from stickslip_mj.maps.calibration import InverseMap
    from stickslip_mj.maps.errormap_result import ErrorMapResult
    from stickslip_mj.maps.measure import Measured, Timing, measure
    from stickslip_mj.physics.drive import Axis, AxisCommand, Drive, Mode
    from stickslip_mj.physics.model import BuiltModel, build_model
    from stickslip_mj.physics.params import Preset, get_preset
    from stickslip_mj.physics.sim import Runner, run_open_loop
    from stickslip_mj.physics.trajectory import Trajectory


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'stickslip_mj' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})

__all__ = [
    "ClosedLoop",
    "ErrorMapResult",
    "Measured",
    "PhysicsScenario",
    "Timing",
    "load_scenario",
    "measure",
    "Axis",
    "AxisCommand",
    "BuiltModel",
    "Drive",
    "InverseMap",
    "LoopResult",
    "LoopSettings",
    "Mode",
    "Preset",
    "Runner",
    "SimulationError",
    "Trajectory",
    "UserError",
    "build_model",
    "get_preset",
    "run_closed_loop",
    "run_open_loop",
    "run_physics",
]
