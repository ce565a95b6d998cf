"""Known object geometry and the monocular camera geometry that turns image points into floor positions.

The camera is anything with the attributes and ``ray`` method of ``CameraLike`` (``biplab.sim.camera.CameraModel``
is one), so vision never needs the simulator. The maths is plain Python on floats: a frame needs a few dozen
three-vector operations, for which numpy's per-call overhead (and its code, cold after every render) costs more
than the arithmetic. ``Pinhole`` holds a camera as floats; the functions here accept it or any ``CameraLike``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

import numpy as np

Vec3 = tuple[float, float, float]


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


class Pinhole:
    """A ``CameraLike`` held as Python floats (position and rotation as tuples), for cheap per-blob maths.

    Rays and projections follow from the pinhole intrinsics and pose, as ``biplab.sim.camera.CameraModel``'s do.
    """

    __slots__ = ("cx", "cy", "fx", "fy", "height", "position", "rotation", "width")

    def __init__(self, camera: CameraLike) -> None:
        self.fx, self.fy, self.cx, self.cy = float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy)
        self.width, self.height = int(camera.width), int(camera.height)
        self.position: Vec3 = tuple(np.asarray(camera.position, float).tolist())
        self.rotation: tuple[Vec3, Vec3, Vec3] = tuple(map(tuple, np.asarray(camera.rotation, float).tolist()))

    def ray(self, u: float, v: float) -> Vec3:
        """Return the unit world direction of the ray through pixel (u, v)."""
        a, b = (u - self.cx) / self.fx, -(v - self.cy) / self.fy
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self.rotation
        d = (r00 * a + r01 * b - r02, r10 * a + r11 * b - r12, r20 * a + r21 * b - r22)
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        return d[0] / n, d[1] / n, d[2] / n

    def project(self, point: Vec3) -> tuple[float, float]:
        """Return the pixel (u, v) of the world ``point`` (in front of the camera)."""
        x, y, z = (p - o for p, o in zip(point, self.position))
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self.rotation
        depth = -(r02 * x + r12 * y + r22 * z)
        return (self.cx + self.fx * (r00 * x + r10 * y + r20 * z) / depth,
                self.cy - self.fy * (r01 * x + r11 * y + r21 * z) / depth)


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


def as_pinhole(camera: CameraLike) -> Pinhole:
    """Return ``camera`` as a ``Pinhole`` (itself when it already is one)."""
    return camera if isinstance(camera, Pinhole) else Pinhole(camera)


def ray_to_plane(camera: CameraLike, u: float, v: float, z: float) -> Vec3 | None:
    """Return where the ray through pixel (u, v) meets the horizontal plane at height ``z``, or None."""
    camera = as_pinhole(camera)
    dx, dy, dz = camera.ray(u, v)
    ox, oy, oz = camera.position
    if dz >= -1e-6 or oz <= z:
        return None  # ray parallel to or rising away from the plane, or camera below it
    t = (z - oz) / dz
    return ox + dx * t, oy + dy * t, oz + dz * t


def bearing_deg(camera: CameraLike, point_world) -> float:
    """Return the horizontal angle (deg) from the camera's heading to ``point_world``, positive to the left."""
    camera = as_pinhole(camera)
    (_, _, r02), (_, _, r12), _ = camera.rotation
    ox, oy, _ = camera.position
    heading = math.atan2(-r12, -r02)
    return math.degrees(math.remainder(math.atan2(float(point_world[1]) - oy, float(point_world[0]) - ox)
                                       - heading, math.tau))


def depth_of(camera: CameraLike, point_world) -> float:
    """Return the depth (m) of ``point_world`` along the camera's view axis."""
    camera = as_pinhole(camera)
    (_, _, r02), (_, _, r12), (_, _, r22) = camera.rotation
    x, y, z = (float(p) - o for p, o in zip(point_world, camera.position))
    return -(x * r02 + y * r12 + z * r22)
