"""The recorded trajectory of an episode, with atomic ``.npz`` save and a validating load."""

from __future__ import annotations

import json
import os
import pathlib
import zipfile
from dataclasses import dataclass, field

import numpy as np

from stickslip_mj.errors import UserError
from stickslip_mj.files import atomic_path

FORMAT = "stickslip_mj.trajectory"
VERSION = 1


def yaw_from_quat(quat: np.ndarray) -> np.ndarray:
    """Heading about world z of unit quaternions [w, x, y, z], (..., 4) -> (...), rad."""
    w, x, y, z = (quat[..., i] for i in range(4))
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_from_yaw(theta: float) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of a rotation by ``theta`` about z."""
    return np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])


def to_body(d: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """World displacements [dx, dy, dtheta] (n, 3) in the body frame at headings (n,), (n, 3)."""
    c, s = np.cos(heading), np.sin(heading)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)


@dataclass(frozen=True)
class Trajectory:
    """A recorded episode, sampled every ``meta['record_every']`` timesteps.

    Attributes:
        t: time, (n,), s.
        pose: body pose in the world [x, y, theta], (n, 3), m, m, rad (theta unwrapped).
        height: platform centre height above the plate, (n,), m.
        leg_deflection: tube tip deflections leg0_x, leg0_y, leg1_x, ..., (n, 6), m.
        voltage: commanded channel voltages in the same order, (n, 6), V.
        quat: platform orientation [w, x, y, z], (n, 4).
        contact_force: per foot [normal, tangent1, tangent2] in the contact frame, (n, 3, 3), N,
            or None when not recorded.
        meta: provenance (preset, model hash, timestep, record_every, ...), JSON-serialisable.
    """

    t: np.ndarray
    pose: np.ndarray
    height: np.ndarray
    leg_deflection: np.ndarray
    voltage: np.ndarray
    quat: np.ndarray
    contact_force: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Span of the record, s."""
        return float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0

    def window(self, t0: float | None = None, t1: float | None = None) -> Trajectory:
        """The samples with t0 <= t <= t1."""
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        keep = (self.t >= lo - 1e-15) & (self.t <= hi + 1e-15)
        cf = None if self.contact_force is None else self.contact_force[keep]
        return Trajectory(self.t[keep], self.pose[keep], self.height[keep],
                          self.leg_deflection[keep], self.voltage[keep], self.quat[keep], cf,
                          dict(self.meta))

    def mean_velocity_world(self) -> np.ndarray:
        """Mean velocity over the record in the world frame [vx, vy, omega], (3,)."""
        if self.duration <= 0:
            return np.zeros(3)
        return (self.pose[-1] - self.pose[0]) / self.duration

    def mean_velocity_body(self) -> np.ndarray:
        """Mean velocity in the body frame at the record's mean heading [ux, uy, omega], (3,).

        The displacement is rotated into the body frame of each sample's heading and integrated,
        so a turning body is handled exactly to first order in the sampling interval.
        """
        if self.duration <= 0:
            return np.zeros(3)
        th = 0.5 * (self.pose[1:, 2] + self.pose[:-1, 2])
        return to_body(np.diff(self.pose, axis=0), th).sum(axis=0) / self.duration

    def save(self, path: str | os.PathLike) -> pathlib.Path:
        """Write to ``path`` (.npz) through a temporary file and a rename."""
        path = pathlib.Path(path)
        arrays = dict(t=self.t, pose=self.pose, height=self.height,
                      leg_deflection=self.leg_deflection, voltage=self.voltage, quat=self.quat)
        if self.contact_force is not None:
            arrays["contact_force"] = self.contact_force
        header = dict(format=FORMAT, version=VERSION, meta=self.meta)
        arrays["header"] = np.array(json.dumps(header))
        return atomic_savez(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory file.

        Raises:
            UserError: missing, corrupt, or not a trajectory file.
        """
        path = pathlib.Path(path)
        if not path.is_file():
            raise UserError(f"trajectory file {path} does not exist")
        try:
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
                header = json.loads(str(z["header"]))
                if header.get("format") != FORMAT:
                    raise UserError(f"{path} is not a stickslip_mj trajectory file")
                if header.get("version") != VERSION:
                    raise UserError(f"{path} has trajectory format version "
                                    f"{header.get('version')!r}; this build reads {VERSION}")
                data = {k: z[k] for k in z.files if k != "header"}
        except UserError:
            raise
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
            raise UserError(f"trajectory file {path} is corrupt ({type(exc).__name__})") from None
        n = len(data.get("t", []))
        shapes = dict(pose=(n, 3), height=(n,), leg_deflection=(n, 6), voltage=(n, 6),
                      quat=(n, 4))
        for key, shape in shapes.items():
            if key not in data or data[key].shape != shape:
                raise UserError(f"trajectory file {path} is corrupt: field {key!r} missing or "
                                f"of the wrong shape")
        if n == 0 or not all(np.isfinite(data[k]).all() for k in ("t", *shapes)):
            raise UserError(f"trajectory file {path} is corrupt: empty or non-finite samples")
        return cls(t=data["t"], pose=data["pose"], height=data["height"],
                   leg_deflection=data["leg_deflection"], voltage=data["voltage"],
                   quat=data["quat"], contact_force=data.get("contact_force"),
                   meta=header.get("meta", {}))


def atomic_savez(path: pathlib.Path, arrays: dict[str, np.ndarray]) -> pathlib.Path:
    """np.savez_compressed to a temporary file in the target folder, then rename onto ``path``."""
    path = pathlib.Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    return path
