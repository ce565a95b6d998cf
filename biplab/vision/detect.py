"""``locate``: find, identify and place the arena objects in one RGB image from a known camera.

Method. Colour: HSV thresholds (hue picks red/blue/green, saturation rejects the grey floor and pale sky, a low
value floor keeps dark lighting). Identity: blue is the cube, green the cylinder; red is split into cube or ball
by shading (a cube's faces are flat, so most interior pixels have almost no brightness gradient; a ball's shading
varies everywhere) together with how well the silhouette fills its enclosing circle. Position: every object is
centrally symmetric about its centre, so the centroid of an unclipped silhouette is (to second order in size over
distance) the image of the centre; its ray meets the plane of the known centre height at the object's centre.
This uses only the floor assumption and the centre height, not the apparent size, so it stays accurate far away
where a blob is a few pixels wide. Blobs cut by the image border or touching another object's blob use only
their trusted edges (the bottom edge meets the floor, the side edges give the centre via the known width).
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from biplab.vision import geometry, localise
from biplab.vision.geometry import OBJECTS, CameraLike
from biplab.vision.localise import Blob

MIN_AREA = 6  # px: smaller blobs are noise or too small to identify
SATURATION_MIN = 110  # 0-255: object colours sit near 220, floor and sky below 40
VALUE_MIN = 35  # 0-255: objects stay brighter than this under the darkest randomised light
HUE_RANGES = {"red": ((0, 10), (170, 180)), "green": ((40, 85),), "blue": ((100, 135),)}  # OpenCV hue, 0-180
FLAT_GRADIENT = 0.04  # |grad V| / mean V per px below which a pixel counts as flat shading
FLAT_WEIGHT = 0.45  # red ball iff circle fill - FLAT_WEIGHT * flat fraction >= BALL_MARGIN (fit on seed 1)
BALL_MARGIN = 0.555
BALL_FLAT_MAX = 0.45  # a cut red blob with more flat interior than this is a cube
BALL_FILL = 0.75  # a red blob too small for shading is a ball when it fills its enclosing circle this well
METHODS = ("ground", "size")


@dataclasses.dataclass(frozen=True)
class Detection:
    """One located object: label, pixel box, confidence and where it is relative to the camera and world."""

    label: str
    bbox: tuple[int, int, int, int]  # x0, y0, x1, y1 px, inclusive-exclusive
    score: float  # 0-1
    range_m: float  # camera centre to object centre
    bearing_deg: float  # horizontal, from the camera heading, positive to the left
    position_world: tuple[float, float, float]  # m

    def __post_init__(self):
        if self.label not in OBJECTS:
            raise ValueError(f"label must be one of {tuple(OBJECTS)}, got {self.label!r}")
        if len(self.bbox) != 4 or not (self.bbox[0] < self.bbox[2] and self.bbox[1] < self.bbox[3]):
            raise ValueError(f"bbox must be (x0, y0, x1, y1) with x0 < x1 and y0 < y1, got {self.bbox!r}")
        if not 0.0 <= self.score <= 1.0:
            raise ValueError(f"score must be in [0, 1], got {self.score!r}")
        if not (math.isfinite(self.range_m) and self.range_m > 0):
            raise ValueError(f"range_m must be finite and > 0, got {self.range_m!r}")
        if len(self.position_world) != 3 or not all(math.isfinite(c) for c in self.position_world):
            raise ValueError(f"position_world must be 3 finite numbers, got {self.position_world!r}")


def validate(rgb, camera) -> None:
    """Raise ValueError saying what was expected when ``rgb`` or ``camera`` cannot be used by ``locate``."""
    if not isinstance(rgb, np.ndarray):
        raise ValueError(f"rgb must be a numpy array (H, W, 3) uint8, got {type(rgb).__name__}")
    if rgb.dtype != np.uint8:
        raise ValueError(f"rgb must have dtype uint8, got {rgb.dtype}")
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb must have shape (H, W, 3), got {rgb.shape}")
    if rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ValueError(f"rgb must not be empty, got shape {rgb.shape}")
    for name in ("fx", "fy", "cx", "cy", "width", "height", "position", "rotation", "ray"):
        if not hasattr(camera, name):
            raise ValueError(f"camera must have attribute {name!r} (a CameraModel), got {type(camera).__name__}")
    if (camera.width, camera.height) != (rgb.shape[1], rgb.shape[0]):
        raise ValueError(f"camera is {camera.width}x{camera.height} px but the image is "
                         f"{rgb.shape[1]}x{rgb.shape[0]} px (width x height); they must match")
    if np.shape(camera.position) != (3,) or np.shape(camera.rotation) != (3, 3):
        raise ValueError(f"camera position must be (3,) and rotation (3, 3), got {np.shape(camera.position)} "
                         f"and {np.shape(camera.rotation)}")
    if not (np.all(np.isfinite(camera.position)) and np.all(np.isfinite(camera.rotation))):
        raise ValueError("camera position and rotation must be finite")
    if not (camera.fx > 0 and camera.fy > 0):
        raise ValueError(f"camera fx and fy must be > 0 px, got {camera.fx!r}, {camera.fy!r}")


def colour_masks(hsv: np.ndarray) -> dict[str, np.ndarray]:
    """Return a uint8 mask (0/255) per object colour of an HSV (OpenCV ranges) image.

    Saturation and value are thresholded once over the whole image; hue is split only inside the bounding box of
    the saturated pixels, which in this arena is a small part of the frame.
    """
    coloured = cv2.inRange(hsv, (0, SATURATION_MIN, VALUE_MIN), (180, 255, 255))
    x, y, w, h = cv2.boundingRect(coloured)
    out = {colour: np.zeros(hsv.shape[:2], np.uint8) for colour in HUE_RANGES}
    if w == 0 or h == 0:
        return out
    hue = hsv[y:y + h, x:x + w, 0]
    keep = coloured[y:y + h, x:x + w]
    for colour, ranges in HUE_RANGES.items():
        mask = cv2.inRange(hue, ranges[0][0], ranges[0][1])
        for lo, hi in ranges[1:]:
            mask |= cv2.inRange(hue, lo, hi)
        out[colour][y:y + h, x:x + w] = mask & keep
    return out


def flat_fraction(value: np.ndarray, blob: np.ndarray) -> float:
    """Return the fraction of a blob's interior pixels whose brightness gradient is near zero (flat faces).

    "Near zero" scales with the blob's radius: a ball's shading changes by about its brightness over its radius.
    """
    interior = cv2.erode(blob, np.ones((3, 3), np.uint8)) > 0
    if interior.sum() < 4:
        return float("nan")
    v = value.astype(np.float32)
    gx = cv2.Sobel(v, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(v, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    grad = np.hypot(gx, gy)[interior]
    radius = math.sqrt(np.count_nonzero(blob) / math.pi)
    return float(np.mean(grad < FLAT_GRADIENT * max(float(v[interior].mean()), 1.0) / radius))


def circle_fill(blob: np.ndarray) -> float:
    """Return the blob's area over the area of its minimum enclosing circle (1 for a disc, ~0.64 for a square)."""
    pts = cv2.findNonZero(blob)
    (_, _), r = cv2.minEnclosingCircle(pts)
    return float(len(pts) / (math.pi * (r + 0.5) ** 2))


def identify(colour: str, value: np.ndarray, blob: np.ndarray, whole: bool = True) -> tuple[str, float]:
    """Return (label, shape confidence 0-1) for a blob of ``colour``; ``whole``: its silhouette is uncut."""
    if colour == "blue":
        return "blue_cube", 1.0
    if colour == "green":
        return "green_cylinder", 1.0
    flat = flat_fraction(value, blob)
    if math.isnan(flat):  # too small for shading: the silhouette alone
        evidence = circle_fill(blob) - BALL_FILL
    elif whole:  # a ball fills its circle and has no flat faces
        evidence = circle_fill(blob) - FLAT_WEIGHT * flat - BALL_MARGIN
    else:  # a cut silhouette says little: shading alone
        evidence = FLAT_WEIGHT * (BALL_FLAT_MAX - flat)
    return ("red_ball" if evidence >= 0 else "red_cube"), min(1.0, 0.5 + abs(evidence) / 0.1)


def _components(masks: dict[str, np.ndarray]):
    """Yield (colour, blob mask, offset, Blob) per blob worth considering; masks are cropped to the blob."""
    any_object = np.zeros_like(next(iter(masks.values())))
    for m in masks.values():
        any_object |= m
    h, w = any_object.shape
    kernel = np.ones((3, 3), np.uint8)
    pad = 3  # px of context around a blob: the ring searched for neighbouring objects
    for colour, mask in masks.items():
        rx, ry, rw, rh = cv2.boundingRect(mask)  # label only the part of the image holding this colour
        if rw == 0 or rh == 0:
            continue
        rx, ry = max(rx - pad, 0), max(ry - pad, 0)
        rw, rh = min(rx + rw + 2 * pad, w) - rx, min(ry + rh + 2 * pad, h) - ry
        n, labels, stats, cents = cv2.connectedComponentsWithStats(mask[ry:ry + rh, rx:rx + rw], connectivity=8)
        for i in range(1, n):
            x, y, bw, bh, area = (int(s) for s in stats[i])
            if area < MIN_AREA:
                continue
            lx, ly = max(x - pad, 0), max(y - pad, 0)
            blob = (labels[ly:y + bh + pad, lx:x + bw + pad] == i).astype(np.uint8) * 255
            x, y, ox, oy = x + rx, y + ry, lx + rx, ly + ry
            ex, ey = ox + blob.shape[1], oy + blob.shape[0]
            cents_i = (cents[i][0] + rx, cents[i][1] + ry)
            ring = (cv2.dilate(blob, kernel, iterations=2) > 0) & (blob == 0) & (any_object[oy:ey, ox:ex] > 0)
            ys, xs = np.nonzero(ring)
            xs, ys = xs + ox, ys + oy
            x1, y1 = x + bw - 1, y + bh - 1
            near = lambda a, b: bool(np.any(np.abs(a - b) <= 2))  # noqa: E731
            trusted = (x > 0 and not near(xs, x - 1), y > 0 and not near(ys, y - 1),
                       x1 < w - 1 and not near(xs, x1 + 1), y1 < h - 1 and not near(ys, y1 + 1))
            yield colour, blob, (ox, oy), Blob(float(cents_i[0]), float(cents_i[1]), x, y, x1, y1, area, trusted)


ROI_STRIDE = 4  # px: the coarse grid on which coloured pixels are first looked for
ROI_MARGIN = 12  # px around the coarse box: more than a grid cell plus every neighbourhood _components inspects


class _Crop:
    """The camera model of a window (x0, y0, width, height) of the image: the same pinhole, shifted centre."""

    def __init__(self, camera: CameraLike, x0: int, y0: int, width: int, height: int) -> None:
        self._camera, self.x0, self.y0 = camera, x0, y0
        self.fx, self.fy = camera.fx, camera.fy
        self.cx, self.cy = camera.cx - x0, camera.cy - y0
        self.width, self.height = width, height
        self.position, self.rotation = camera.position, camera.rotation

    def ray(self, u: float, v: float) -> np.ndarray:
        """Return the world direction of the ray through crop pixel (u, v)."""
        return self._camera.ray(u + self.x0, v + self.y0)

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """Return crop pixel coordinates (u right, v down) and depth along the view axis, (N, 3)."""
        rel = np.atleast_2d(np.asarray(points_world, dtype=float)) - np.asarray(self.position, dtype=float)
        cam = rel @ np.asarray(self.rotation, dtype=float)  # world -> camera frame (MuJoCo: looks along -z)
        depth = -cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.cx + self.fx * cam[:, 0] / depth
            v = self.cy - self.fy * cam[:, 1] / depth
        return np.column_stack([u, v, depth])


def locate(rgb: np.ndarray, camera: CameraLike, method: str = "ground") -> list[Detection]:
    """Return the arena objects found in ``rgb`` (HxWx3 uint8 RGB) seen by ``camera``, best score first.

    Coloured pixels are first found on a coarse grid (every ``ROI_STRIDE``-th pixel); the full-resolution work then
    runs only inside their bounding box plus ``ROI_MARGIN``. Every blob of at least ROI_STRIDE x ROI_STRIDE pixels
    has a grid sample, and the margin keeps every blob away from the window's edges unless it touches the image's.
    """
    validate(rgb, camera)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    coarse = cv2.cvtColor(np.ascontiguousarray(rgb[::ROI_STRIDE, ::ROI_STRIDE]), cv2.COLOR_RGB2HSV)
    x, y, w, h = cv2.boundingRect(cv2.inRange(coarse, (0, SATURATION_MIN, VALUE_MIN), (180, 255, 255)))
    if w == 0 or h == 0:
        return []
    height, width = rgb.shape[:2]
    x0, y0 = max(x * ROI_STRIDE - ROI_MARGIN, 0), max(y * ROI_STRIDE - ROI_MARGIN, 0)
    x1 = min((x + w) * ROI_STRIDE + ROI_MARGIN, width)
    y1 = min((y + h) * ROI_STRIDE + ROI_MARGIN, height)
    crop = _Crop(camera, x0, y0, x1 - x0, y1 - y0)
    found = _locate_window(rgb[y0:y1, x0:x1], crop, method)  # a view: OpenCV takes row-strided arrays
    return [dataclasses.replace(d, bbox=(d.bbox[0] + x0, d.bbox[1] + y0, d.bbox[2] + x0, d.bbox[3] + y0))
            for d in found]


def _locate_window(rgb: np.ndarray, camera, method: str) -> list[Detection]:
    """``locate`` on an image window whose camera model is ``camera`` (already validated)."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    value = hsv[:, :, 2]
    out = []
    for colour, mask, (ox, oy), blob in _components(colour_masks(hsv)):
        roi = value[oy:oy + mask.shape[0], ox:ox + mask.shape[1]]
        label, shape_conf = identify(colour, roi, mask, blob.whole)
        p = localise.centre(camera, OBJECTS[label], blob, method)
        if p is None:
            continue
        size_conf = min(1.0, blob.area / 100.0)
        score = size_conf * shape_conf * (1.0 if blob.whole else 0.8)
        rng = float(np.linalg.norm(p - np.asarray(camera.position, float)))
        out.append(Detection(label, (blob.x0, blob.y0, blob.x1 + 1, blob.y1 + 1), round(score, 4), rng,
                             geometry.bearing_deg(camera, p), tuple(float(c) for c in p)))
    return sorted(out, key=lambda d: -d.score)
