"""The control-rate logs of a run (physics or kinematic, one robot or a team) as checked files.

``stickslip navigate --model physics`` writes, beside each robot's physics trajectory, the log of
the loop at its control instants: the true pose, the pose the controller was given, the camera's
measurement, the request and the direction chosen, the distance to the goal and the clearance;
a team's log holds every robot's, with the gaps between each pair. Both go through
:class:`stickslip_mj.core.schema.Schema` when written (a value it would refuse is never written) and
when read (:func:`read_control_log`, :func:`read_team_log`); the run's summary is the header's
``summary`` object. Version 2: version 1 kept the summary as a text array.

``stickslip navigate --model kinematic`` writes the kinematic run's log through the same schema
(:func:`write_kinematic_log`, :func:`read_kinematic_log`): the pose, the request, the error the
Section IV model added, the direction, the distance and the clearance at each control instant,
and for a team the pair gaps. Version 2: version 1 was written unchecked, without the summary.
"""

from __future__ import annotations

import os
import pathlib
from typing import Any

import numpy as np

from stickslip_mj.core.files import NpzData
from stickslip_mj.core.schema import SPEED_MAX, SPIN_MAX, TIME_MAX, Array, Schema, Section
from stickslip_mj.physics.trajectory import HEADING_MAX, POSITION_MAX

CONTROL_LOG = "stickslip_mj.control_log"
TEAM_LOG = "stickslip_mj.team_log"
KINEMATIC_LOG = "stickslip_mj.kinematic_run"
KINEMATIC_TEAM_LOG = "stickslip_mj.kinematic_team_run"
VERSION = 2

_POSE = (POSITION_MAX, POSITION_MAX, HEADING_MAX)
_LOW_POSE = tuple(-v for v in _POSE)
_POSE_UNITS = ("m", "m", "rad")
_U = (SPEED_MAX, SPEED_MAX, SPIN_MAX)
_U_UNITS = ("m/s", "m/s", "rad/s")
# direction: -2 while not moving (held for a camera frame), -1 the whole-space law, else the
# index of the favoured direction, one of at most the 26 of the cube (controllers.directions).
_DIRECTION = (-2, 25)
# distances on the plate: at most across the 1 m bound of a world; a clearance is negative only
# by an overlap, less than that.
_DISTANCE = 2 * POSITION_MAX


def _pose_array(name: str, shape: tuple, nan_ok: bool = False) -> Array:
    return Array(name, shape, _LOW_POSE, _POSE, _POSE_UNITS, nan_ok=nan_ok)


def _velocity_array(name: str, shape: tuple, physical: bool = True) -> Array:
    # The kinematic model's u_max is the scenario's, any finite speed: only finite is checked.
    if not physical:
        return Array(name, shape, unit=_U_UNITS)
    return Array(name, shape, tuple(-v for v in _U), _U, _U_UNITS)


def _loop_arrays(lead: tuple, sensed: bool = True) -> tuple[Array, ...]:
    """The per-instant arrays of one robot (``lead`` = ("m",)) or a team (("m", "n")).

    ``sensed``: the poses the controller was given and the camera measured (the physics loop);
    the kinematic model has the error the Section IV model added to the request instead.
    """
    seen = (_pose_array("used", (*lead, 3), nan_ok=True),  # NaN until the first camera frame
            _pose_array("measured", (*lead, 3), nan_ok=True),  # NaN in periods without a frame
            ) if sensed else (_velocity_array("error", (*lead, 3), physical=False),)
    return (
        Array("t", ("m",), 0, TIME_MAX, "s", increasing=True),
        _pose_array("q", (*lead, 3)),
        *seen,
        _velocity_array("u", (*lead, 3), physical=sensed),
        Array("direction", lead, *_DIRECTION),
        Array("distance", lead, 0, _DISTANCE, "m"),
        Array("clearance", lead, -_DISTANCE, _DISTANCE, "m"),
    )


def _team_arrays() -> tuple[Array, ...]:
    """What a team's log holds besides the per-instant arrays: pair gaps, goals, radii."""
    return (Array("pairwise_clearance", ("m", "p"), -_DISTANCE, _DISTANCE, "m"),
            Array("pairs", ("p", 2), 0, None),
            _pose_array("goal", ("n", 3)),
            Array("radius", ("n",), 0, POSITION_MAX, "m"))


SUMMARY = Section("summary", ())

CONTROL_SCHEMA = Schema(
    what="control log", format=CONTROL_LOG, version=VERSION, fields=(SUMMARY,),
    arrays=(*_loop_arrays(("m",)), _pose_array("goal", (3,))), minimum={"m": 1})

TEAM_SCHEMA = Schema(
    what="team control log", format=TEAM_LOG, version=VERSION, fields=(SUMMARY,),
    arrays=(*_loop_arrays(("m", "n")), *_team_arrays()), minimum={"m": 1, "n": 2})

KINEMATIC_SCHEMA = Schema(
    what="kinematic run log", format=KINEMATIC_LOG, version=VERSION, fields=(SUMMARY,),
    arrays=(*_loop_arrays(("m",), sensed=False), _pose_array("goal", (3,))), minimum={"m": 1})

KINEMATIC_TEAM_SCHEMA = Schema(
    what="kinematic team run log", format=KINEMATIC_TEAM_LOG, version=VERSION,
    fields=(SUMMARY,), arrays=(*_loop_arrays(("m", "n"), sensed=False), *_team_arrays()),
    minimum={"m": 1, "n": 1})  # a [[robots]] file of one robot runs as a team of one


def write_control_log(path: str | os.PathLike, arrays: dict[str, np.ndarray],
                      summary: dict[str, Any]) -> pathlib.Path:
    """Write one robot's control log (checked as :func:`read_control_log` reads it)."""
    return CONTROL_SCHEMA.write(path, dict(summary=summary), arrays)


def write_team_log(path: str | os.PathLike, arrays: dict[str, np.ndarray],
                   summary: dict[str, Any]) -> pathlib.Path:
    """Write a team's control log (checked as :func:`read_team_log` reads it)."""
    return TEAM_SCHEMA.write(path, dict(summary=summary), arrays)


def read_control_log(path: str | os.PathLike) -> NpzData:
    """Read one robot's control log, every field checked.

    Raises:
        UserError: missing, corrupt or foreign file, or a field the schema refuses.
    """
    return CONTROL_SCHEMA.read(path)


def read_team_log(path: str | os.PathLike) -> NpzData:
    """Read a team's control log, every field checked (as :func:`read_control_log`)."""
    return TEAM_SCHEMA.read(path)


def write_kinematic_log(path: str | os.PathLike, arrays: dict[str, np.ndarray],
                        summary: dict[str, Any], *, team: bool = False) -> pathlib.Path:
    """Write a kinematic run's log (one robot, or ``team``), checked as it is read."""
    schema = KINEMATIC_TEAM_SCHEMA if team else KINEMATIC_SCHEMA
    return schema.write(path, dict(summary=summary), arrays)


def read_kinematic_log(path: str | os.PathLike, *, team: bool = False) -> NpzData:
    """Read a kinematic run's log (one robot, or ``team``), every field checked."""
    return (KINEMATIC_TEAM_SCHEMA if team else KINEMATIC_SCHEMA).read(path)
