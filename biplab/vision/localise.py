"""Monocular placement of one blob: from its pixels, the trusted edges and the known object size to a world centre."""

from __future__ import annotations

import math
from typing import NamedTuple

from biplab.vision import geometry
from biplab.vision.geometry import CameraLike, ObjectSpec, Pinhole, Vec3, ray_to_plane


class Blob(NamedTuple):
    """A connected blob: centroid (px), inclusive pixel extent and which of its edges are real object edges."""

    u: float
    v: float
    x0: int
    y0: int
    x1: int  # inclusive
    y1: int  # inclusive
    area: int
    trusted: tuple[bool, bool, bool, bool]  # left, top, right, bottom: not cut by the border or another blob

    @property
    def whole(self) -> bool:
        """Return True when no edge is cut or occluded."""
        return all(self.trusted)


def _push_along_view(camera: Pinhole, point: Vec3, metres: float, z: float) -> Vec3:
    """Move a point ``metres`` further from the camera horizontally and set its height to ``z``."""
    dx, dy = point[0] - camera.position[0], point[1] - camera.position[1]
    n = math.hypot(dx, dy)
    if n <= 1e-9:
        return point[0], point[1], z
    return point[0] + dx / n * metres, point[1] + dy / n * metres, z


def centre(camera: CameraLike, spec: ObjectSpec, blob: Blob, method: str = "ground") -> Vec3 | None:
    """Return the object's world centre (x, y, z) estimated from ``blob``, or None when it cannot be placed.

    ``method="ground"`` (default) intersects the centre's ray with the plane of the known centre height;
    ``method="size"`` takes the range from the apparent width instead (worse far away; for comparison).
    """
    camera = geometry.as_pinhole(camera)
    left, top, right, bottom = blob.trusted
    if method == "size":
        if not (left and right):
            return None
        width_px = blob.x1 - blob.x0 + 1
        depth = camera.fx * spec.width / width_px
        d = camera.ray(blob.u, blob.v)
        (_, _, r02), (_, _, r12), (_, _, r22) = camera.rotation
        t = depth / -(d[0] * r02 + d[1] * r12 + d[2] * r22)
        return tuple(o + di * t for o, di in zip(camera.position, d))
    if blob.whole:
        return ray_to_plane(camera, blob.u, blob.v, spec.centre_height)
    # Part of the silhouette is missing: use the bbox middle along each axis with both edges, else one edge.
    u = 0.5 * (blob.x0 + blob.x1) if (left and right) else blob.u
    if top and bottom:
        p = ray_to_plane(camera, u, 0.5 * (blob.y0 + blob.y1), spec.centre_height)
    elif bottom:  # the lowest silhouette point is the near foot of the object, on the floor
        near = ray_to_plane(camera, u, blob.y1 + 0.5, 0.0)
        p = None if near is None else _push_along_view(camera, near, spec.radius, spec.centre_height)
    elif top:  # the highest point is the far top edge
        far = ray_to_plane(camera, u, blob.y0 - 0.5, 2 * spec.centre_height)
        p = None if far is None else _push_along_view(camera, far, -spec.radius, spec.centre_height)
    else:
        return None
    if p is None or (left and right):
        return p
    # One side edge is missing: the centre lies half the known width in from the trusted side.
    depth = geometry.depth_of(camera, p)
    if depth <= 0 or not (left or right):
        return p
    half = camera.fx * spec.width / 2.0 / depth
    u = (blob.x0 - 0.5 + half) if left else (blob.x1 + 0.5 - half)
    q = ray_to_plane(camera, u, camera.project(p)[1], spec.centre_height)
    return p if q is None else q
