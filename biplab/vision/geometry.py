"""Known object geometry and the monocular camera geometry that turns image points into floor positions.

Everything here is pure numpy. The camera is anything with the attributes and ``ray`` method of ``CameraLike``
(``biplab.sim.camera.CameraModel`` is one), so vision never needs the simulator.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

import numpy as np


class CameraLike(Protocol):
    """A pinhole camera: intrinsics (px), image size and world pose; MuJoCo convention (looks along its -z)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    position: np.ndarray  # (3,) world metres
    rotation: np.ndarray  # (3, 3) camera -> world

    def ray(self, u: float, v: float) -> np.ndarray:
        """Return the unit world direction of the ray through pixel (u, v)."""


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """The known size of one arena object, standing on the floor (z = 0) with a vertical axis."""

    label: str
    colour: str  # "red", "blue" or "green"
    shape: str  # "cube", "ball" or "cylinder"
    centre_height: float  # m above the floor
    radius: float  # m, typical horizontal half-extent (cube: between half edge and half diagonal)
    width: float  # m, apparent horizontal width used for range from size (cube: mean over yaw)

    def __post_init__(self):
        if self.colour not in ("red", "blue", "green"):
            raise ValueError(f"colour must be red, blue or green, got {self.colour!r}")
        if self.shape not in ("cube", "ball", "cylinder"):
            raise ValueError(f"shape must be cube, ball or cylinder, got {self.shape!r}")
        for name in ("centre_height", "radius", "width"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 m, got {getattr(self, name)!r}")


_CUBE_MEAN_HALF = 0.1 * 4 / math.pi  # m: half-width of a 0.2 m cube averaged over yaw (0.1 face-on, 0.141 corner)
OBJECTS = {
    "red_cube": ObjectSpec("red_cube", "red", "cube", 0.10, _CUBE_MEAN_HALF, 2 * _CUBE_MEAN_HALF),
    "red_ball": ObjectSpec("red_ball", "red", "ball", 0.10, 0.10, 0.20),
    "blue_cube": ObjectSpec("blue_cube", "blue", "cube", 0.10, _CUBE_MEAN_HALF, 2 * _CUBE_MEAN_HALF),
    "green_cylinder": ObjectSpec("green_cylinder", "green", "cylinder", 0.15, 0.08, 0.16),
}


def ray_to_plane(camera: CameraLike, u: float, v: float, z: float) -> np.ndarray | None:
    """Return where the ray through pixel (u, v) meets the horizontal plane at height ``z``, or None."""
    d = camera.ray(u, v)
    origin = np.asarray(camera.position, dtype=float)
    if d[2] >= -1e-6 or origin[2] <= z:
        return None  # ray parallel to or rising away from the plane, or camera below it
    return origin + d * ((z - origin[2]) / d[2])


def bearing_deg(camera: CameraLike, point_world: np.ndarray) -> float:
    """Return the horizontal angle (deg) from the camera's heading to ``point_world``, positive to the left."""
    forward = -np.asarray(camera.rotation, dtype=float)[:, 2]
    to = np.asarray(point_world, dtype=float) - np.asarray(camera.position, dtype=float)
    heading = math.atan2(forward[1], forward[0])
    return math.degrees(math.remainder(math.atan2(to[1], to[0]) - heading, math.tau))


def depth_of(camera: CameraLike, point_world: np.ndarray) -> float:
    """Return the depth (m) of ``point_world`` along the camera's view axis."""
    to = np.asarray(point_world, dtype=float) - np.asarray(camera.position, dtype=float)
    return float(-(to @ np.asarray(camera.rotation, dtype=float)[:, 2]))
