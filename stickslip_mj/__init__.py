"""stickslip_mj: piezoelectric stick-slip micro-robots in MuJoCo, steered by navigation functions.

The physics core is in :mod:`stickslip_mj.model` (MJCF through MjSpec), :mod:`stickslip_mj.drive`
(sawtooth waveforms), :mod:`stickslip_mj.sim` (C-speed rollouts) and :mod:`stickslip_mj.loop`
(closed loop); the controllers are in the separate package ``controllers``.
"""

from stickslip_mj.calibration import InverseMap
from stickslip_mj.drive import Axis, AxisCommand, Drive, Mode
from stickslip_mj.episodes import run_physics
from stickslip_mj.errors import SimulationError, UserError
from stickslip_mj.loop import LoopResult, LoopSettings, run_closed_loop
from stickslip_mj.model import BuiltModel, build_model
from stickslip_mj.params import Preset, get_preset
from stickslip_mj.sim import Runner, run_open_loop
from stickslip_mj.trajectory import Trajectory

__all__ = [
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
