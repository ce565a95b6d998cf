"""Zero-moment point and support polygon: pure functions on arrays (metres, newtons, seconds)."""

from __future__ import annotations

import math

import numpy as np

GRAVITY = 9.81  # m/s^2


def centre_of_pressure(points: np.ndarray, normal_forces: np.ndarray) -> np.ndarray | None:
    """Return the force-weighted mean (x, y) of contact points, or None when no force acts."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    forces = np.clip(np.asarray(normal_forces, dtype=float).reshape(-1), 0.0, None)
    total = forces.sum()
    if points.shape[0] == 0 or total <= 0.0:
        return None
    return (points[:, :2] * forces[:, None]).sum(axis=0) / total


def cart_table_zmp(com: np.ndarray, com_acc: np.ndarray, com_height: float | None = None) -> np.ndarray:
    """Return the cart-table ZMP of eq. (3): p = c_xy - (z_c / g) * c''_xy.

    ``com_height`` is the height of the CoM above the floor (the table's height); it defaults to ``com[2]``.
    """
    com = np.asarray(com, dtype=float)
    acc = np.asarray(com_acc, dtype=float)
    z_c = float(com[2]) if com_height is None else float(com_height)
    return com[:2] - (z_c / GRAVITY) * acc[:2]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Return the convex hull of 2-D points, counter-clockwise, without repeating the first vertex.

    Andrew's monotone chain on plain tuples: contact sets have a handful of points, where numpy's per-call
    overhead would dominate (this runs every control tick).
    """
    return convex_hull_xy(np.asarray(points, dtype=float).reshape(-1, 2).tolist())


def convex_hull_xy(points) -> np.ndarray:
    """``convex_hull`` of 2-D points given as (x, y) pairs of Python floats."""
    pts = sorted({(round(x, 9), round(y, 9)) for x, y in points})
    if len(pts) <= 2:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def signed_margin(point: np.ndarray, hull: np.ndarray) -> float:
    """Return the distance from ``point`` to the hull's boundary: positive inside, negative outside.

    A hull of fewer than three vertices has no inside; the margin is then minus the distance to it
    (``-inf`` for an empty hull).
    """
    p = np.asarray(point, dtype=float)[:2]
    hull = np.asarray(hull, dtype=float).reshape(-1, 2)
    if len(hull) == 0:
        return float("-inf")
    if len(hull) == 1:
        return -float(np.linalg.norm(p - hull[0]))
    p0, p1 = float(p[0]), float(p[1])
    vertices = hull.tolist()
    if not all(math.isfinite(v) for v in (p0, p1, *(c for xy in vertices for c in xy))):
        return _signed_margin_arrays(p, hull)
    # The same arithmetic as ``_signed_margin_arrays``, operation for operation (IEEE doubles round the same in
    # Python as in numpy's ufuncs, sqrt included), on plain floats: a hull has a handful of vertices and this runs
    # every control tick, where numpy's per-call overhead would dominate.
    distance, inside = math.inf, True
    for (ax, ay), (bx, by) in zip(vertices, vertices[1:] + vertices[:1]):
        ex, ey = bx - ax, by - ay
        rx, ry = p0 - ax, p1 - ay
        length = math.sqrt(ex * ex + ey * ey)
        if length == 0:
            length = 1e-12
        t = min(max((rx * ex + ry * ey) / (length * length), 0.0), 1.0)
        gx, gy = p0 - (ax + ex * t), p1 - (ay + ey * t)
        distance = min(distance, math.sqrt(gx * gx + gy * gy))
        inside = inside and ex * ry - ey * rx >= 0  # counter-clockwise hull: inside when left of every edge
    return distance if len(vertices) >= 3 and inside else -distance


def inside(point: np.ndarray, hull: np.ndarray) -> bool:
    """``signed_margin(point, hull) >= 0`` for a hull of three or more vertices (False for fewer), without the
    distances where the point is left of every edge: the same products and differences as ``signed_margin``'s test,
    which then returns a distance >= 0; anywhere else (outside, or a non-finite value) it asks ``signed_margin``
    itself. The ZMP-inside ratios ask this every control tick."""
    hull = np.asarray(hull, dtype=float).reshape(-1, 2)
    if len(hull) < 3:
        return False
    p0, p1 = float(point[0]), float(point[1])
    vertices = hull.tolist()
    if not all(math.isfinite(v) for v in (p0, p1, *(c for xy in vertices for c in xy))):
        return signed_margin(point, hull) >= 0
    for (ax, ay), (bx, by) in zip(vertices, vertices[1:] + vertices[:1]):
        if not (bx - ax) * (p1 - ay) - (by - ay) * (p0 - ax) >= 0:
            return signed_margin(point, hull) >= 0
    return True


def _signed_margin_arrays(p: np.ndarray, hull: np.ndarray) -> float:
    """``signed_margin`` for two or more vertices on arrays (also for non-finite input, whose NaNs it keeps)."""
    edges = np.roll(hull, -1, axis=0) - hull
    rel = p - hull
    lengths = np.linalg.norm(edges, axis=1)
    lengths[lengths == 0] = 1e-12
    t = np.clip((rel * edges).sum(axis=1) / lengths**2, 0.0, 1.0)
    nearest = hull + edges * t[:, None]
    distance = float(np.min(np.linalg.norm(p - nearest, axis=1)))
    if len(hull) < 3:
        return -distance
    cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
    return distance if np.all(cross >= 0) else -distance
