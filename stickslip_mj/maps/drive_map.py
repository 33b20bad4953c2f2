"""The interface every drive map offers: a body velocity request in, axis commands out.

A drive map turns a law's request ``u`` (body frame, ``[vx m/s, vy m/s, omega rad/s]``) into the
sawtooth commands of the three actuation axes. Three implement it:
:class:`~stickslip_mj.maps.calibration.InverseMap` (the calibrated laws, superposed),
:class:`~stickslip_mj.maps.strategies.DrivePlanner` (budget and vector planning on top of it) and
:class:`~stickslip_mj.maps.whole_space.WholeSpaceMap` (the learned whole-space map). The closed
loop (:mod:`stickslip_mj.closed_loop.loop`) sees only this interface.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from stickslip_mj.physics.drive import Axis, AxisCommand


@runtime_checkable
class DriveMap(Protocol):
    """u (body frame, SI) -> one :class:`AxisCommand` per actuation axis."""

    def commands(self, u: np.ndarray, *, saturate: bool = False) -> dict[Axis, AxisCommand]:
        """The axis commands that perform ``u``.

        Args:
            u: the request, ``(3,)``: vx m/s, vy m/s, omega rad/s, body frame.
            saturate: clip a request beyond the calibrated range per axis, instead of refusing
                it.

        Returns:
            One command per actuation axis (x, y, theta).

        Raises:
            UserError: ``u`` not 3 finite numbers, or (without ``saturate``) beyond the
                calibrated range.
        """
        ...
