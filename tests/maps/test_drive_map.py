"""The DriveMap interface (stickslip_mj/maps/drive_map.py): every drive map the loop can be given.

The closed loop sees only ``commands(u, *, saturate)``; these tests hold the three maps to the
declared signature and to what it promises: a command for every actuation axis, a one-line
UserError for a request that is not 3 finite numbers or, without ``saturate``, beyond the
calibrated range.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from stickslip_mj.closed_loop.loop import commands_for
from stickslip_mj.core.errors import UserError
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.drive_map import DriveMap
from stickslip_mj.maps.strategies import planner
from stickslip_mj.maps.whole_space import WholeSpaceData, WholeSpaceMap
from stickslip_mj.physics.drive import AXIS_ORDER, AxisCommand

MAPS = ("superpose", "budget", "vector", "learned")


@pytest.fixture(scope="module")
def inverse(as_built):
    return InverseMap.for_model(as_built)


@pytest.fixture(scope="module")
def learned(inverse, as_built):
    # Fitting the whole-space map's forward response costs seconds: once for the module.
    return WholeSpaceMap(WholeSpaceData.for_model(as_built), inverse, as_built)


@pytest.fixture
def drive(request, inverse, as_built):
    name = request.param
    if name == "superpose":
        return inverse
    if name == "learned":
        return request.getfixturevalue("learned")
    return planner(inverse, as_built.preset.robot, name)


def _parameters(fn):
    return [(p.name, p.kind, p.default) for p in inspect.signature(fn).parameters.values()]


@pytest.mark.parametrize("drive", MAPS, indirect=True)
def test_every_drive_map_offers_the_declared_signature(drive):
    m = drive
    assert isinstance(m, DriveMap)
    assert _parameters(type(m).commands) == _parameters(DriveMap.commands)


@pytest.mark.parametrize("drive", MAPS, indirect=True)
def test_every_drive_map_commands_every_axis_and_refuses_in_one_line(drive, inverse):
    m = drive
    u = 0.3 * inverse.u_limits * np.array([1.0, -1.0, 1.0])  # inside every map's range
    cmds = m.commands(u)
    assert set(cmds) == set(AXIS_ORDER)
    assert all(isinstance(c, AxisCommand) for c in cmds.values())
    assert set(commands_for(m, u)) == set(AXIS_ORDER)
    for bad in (np.array([np.nan, 0.0, 0.0]), np.zeros(2)):
        with pytest.raises(UserError) as exc:
            m.commands(bad)
        assert "\n" not in str(exc.value)
    far = 1e3 * inverse.u_limits  # a thousand times the calibrated range
    with pytest.raises(UserError) as exc:
        m.commands(far)
    assert "\n" not in str(exc.value)
    assert set(m.commands(far, saturate=True)) == set(AXIS_ORDER)
