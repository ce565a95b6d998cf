"""Monocular placement of one blob: from its pixels, the trusted edges and the known object size to a world centre."""

from __future__ import annotations

import dataclasses

import numpy as np

from biplab.vision import geometry
from biplab.vision.geometry import CameraLike, ObjectSpec


@dataclasses.dataclass(frozen=True)
class Blob:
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


def _from_ray(camera: CameraLike, u: float, v: float, z: float) -> np.ndarray | None:
    return geometry.ray_to_plane(camera, u, v, z)


def _push_along_view(camera: CameraLike, point: np.ndarray, metres: float) -> np.ndarray:
    """Move a floor-level point ``metres`` further from the camera horizontally."""
    d = point[:2] - np.asarray(camera.position, float)[:2]
    n = np.linalg.norm(d)
    out = point.copy()
    if n > 1e-9:
        out[:2] += d / n * metres
    return out


def centre(camera: CameraLike, spec: ObjectSpec, blob: Blob, method: str = "ground") -> np.ndarray | None:
    """Return the object's world centre (3,) estimated from ``blob``, or None when it cannot be placed.

    ``method="ground"`` (default) intersects the centre's ray with the plane of the known centre height;
    ``method="size"`` takes the range from the apparent width instead (worse far away; for comparison).
    """
    left, top, right, bottom = blob.trusted
    if method == "size":
        if not (left and right):
            return None
        width_px = blob.x1 - blob.x0 + 1
        depth = camera.fx * spec.width / width_px
        d = camera.ray(blob.u, blob.v)
        fwd = -np.asarray(camera.rotation, float)[:, 2]
        return np.asarray(camera.position, float) + d * (depth / float(d @ fwd))
    if blob.whole:
        return _from_ray(camera, blob.u, blob.v, spec.centre_height)
    # Part of the silhouette is missing: use the bbox middle along each axis with both edges, else one edge.
    u = 0.5 * (blob.x0 + blob.x1) if (left and right) else blob.u
    if top and bottom:
        p = _from_ray(camera, u, 0.5 * (blob.y0 + blob.y1), spec.centre_height)
    elif bottom:  # the lowest silhouette point is the near foot of the object, on the floor
        near = _from_ray(camera, u, blob.y1 + 0.5, 0.0)
        p = None if near is None else _push_along_view(camera, near, spec.radius)
        if p is not None:
            p[2] = spec.centre_height
    elif top:  # the highest point is the far top edge
        far = _from_ray(camera, u, blob.y0 - 0.5, 2 * spec.centre_height)
        p = None if far is None else _push_along_view(camera, far, -spec.radius)
        if p is not None:
            p[2] = spec.centre_height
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
    v_c = camera.project(p[None])[0, 1] if hasattr(camera, "project") else blob.v
    q = _from_ray(camera, u, v_c, spec.centre_height)
    return p if q is None else q
