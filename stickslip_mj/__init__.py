"""stickslip_mj: piezoelectric stick-slip micro-robots in MuJoCo, steered by navigation functions.

The package is grouped by stage: :mod:`stickslip_mj.physics` (parameters, MJCF through MjSpec,
sawtooth waveforms, C-speed rollouts), :mod:`stickslip_mj.maps` (steady-motion measurements,
inverse maps, error maps), :mod:`stickslip_mj.viz` (rendering and figures) and
:mod:`stickslip_mj.closed_loop` (camera, estimator, closed loop). The controllers are in the
separate package ``controllers``, which imports no MuJoCo.
"""

from stickslip_mj.closed_loop.episodes import run_physics
from stickslip_mj.closed_loop.loop import ClosedLoop, LoopResult, LoopSettings, run_closed_loop
from stickslip_mj.closed_loop.scenario import PhysicsScenario, load_scenario
from stickslip_mj.errors import SimulationError, UserError
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.errormap import ErrorMapResult
from stickslip_mj.maps.measure import Measured, Timing, measure
from stickslip_mj.physics.drive import Axis, AxisCommand, Drive, Mode
from stickslip_mj.physics.model import BuiltModel, build_model
from stickslip_mj.physics.params import Preset, get_preset
from stickslip_mj.physics.sim import Runner, run_open_loop
from stickslip_mj.physics.trajectory import Trajectory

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
