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
        if len(self.position_world) != 3 or not all(map(math.isfinite, self.position_world)):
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
    position, rotation = camera.position, camera.rotation
    shapes = (getattr(position, "shape", None), getattr(rotation, "shape", None))  # ndarray: no np.shape call
    if shapes != ((3,), (3, 3)):
        shapes = (np.shape(position), np.shape(rotation))
        if shapes != ((3,), (3, 3)):
            raise ValueError(f"camera position must be (3,) and rotation (3, 3), got {shapes[0]} and {shapes[1]}")
    # math.isfinite on a list: numpy's ufunc machinery is slow to run cold, as it is after every render
    if not all(map(math.isfinite, [*np.ravel(position).tolist(), *np.ravel(rotation).tolist()])):
        raise ValueError("camera position and rotation must be finite")
    if not (camera.fx > 0 and camera.fy > 0):
        raise ValueError(f"camera fx and fy must be > 0 px, got {camera.fx!r}, {camera.fy!r}")


def colour_masks(hsv: np.ndarray) -> dict[str, np.ndarray]:
    """Return a uint8 mask (0/255) per object colour of an HSV (OpenCV ranges) image.

    One ``inRange`` per hue range tests hue, saturation and value together (``locate`` already works on a small
    window around the coloured pixels, so there is nothing left to gain by cropping further).
    """
    out = {}
    for colour, ranges in HUE_RANGES.items():
        mask = None
        for lo, hi in ranges:
            part = cv2.inRange(hsv, (lo, SATURATION_MIN, VALUE_MIN), (hi, 255, 255))
            mask = part if mask is None else cv2.bitwise_or(mask, part, dst=mask)
        out[colour] = mask
    return out


_ERODE = np.ones((3, 3), np.uint8)
_RING = np.ones((5, 5), np.uint8)  # one 5x5 dilation: the same as two 3x3 ones


def flat_fraction(value: np.ndarray, blob: np.ndarray, area: int | None = None) -> float:
    """Return the fraction of a blob's interior pixels whose brightness gradient is near zero (flat faces).

    "Near zero" scales with the blob's radius: a ball's shading changes by about its brightness over its radius.
    ``value`` is uint8 (or float), ``blob`` a uint8 mask (any non-zero value is inside), ``area`` its pixel count
    when already known. All of it is OpenCV calls on the blob's box (no numpy ufuncs: cold after every render).
    """
    interior = cv2.erode(blob, _ERODE)
    n = cv2.countNonZero(interior)
    if n < 4:
        return float("nan")
    v = value if value.dtype in (np.uint8, np.float32) else value.astype(np.float32)
    # |grad V| = hypot(Sobel x, Sobel y) / 8; Sobel of uint8 into float32 is exact, so compare 8 |grad| instead.
    grad8 = cv2.magnitude(cv2.Sobel(v, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(v, cv2.CV_32F, 0, 1, ksize=3))
    mean_v = cv2.mean(v, mask=interior)[0]
    radius = math.sqrt((cv2.countNonZero(blob) if area is None else area) / math.pi)
    flat = cv2.compare(grad8, FLAT_GRADIENT * max(mean_v, 1.0) / radius * 8.0, cv2.CMP_LT)
    return cv2.countNonZero(cv2.bitwise_and(flat, interior, dst=flat)) / n


def circle_fill(blob: np.ndarray) -> float:
    """Return the blob's area over the area of its minimum enclosing circle (1 for a disc, ~0.64 for a square)."""
    pts = cv2.findNonZero(blob)
    (_, _), r = cv2.minEnclosingCircle(pts)
    return float(len(pts) / (math.pi * (r + 0.5) ** 2))


def identify(colour: str, value: np.ndarray, blob: np.ndarray, whole: bool = True,
             area: int | None = None) -> tuple[str, float]:
    """Return (label, shape confidence 0-1) for a blob of ``colour``; ``whole``: its silhouette is uncut."""
    if colour == "blue":
        return "blue_cube", 1.0
    if colour == "green":
        return "green_cylinder", 1.0
    flat = flat_fraction(value, blob, area)
    if math.isnan(flat):  # too small for shading: the silhouette alone
        evidence = circle_fill(blob) - BALL_FILL
    elif whole:  # a ball fills its circle and has no flat faces
        evidence = circle_fill(blob) - FLAT_WEIGHT * flat - BALL_MARGIN
    else:  # a cut silhouette says little: shading alone
        evidence = FLAT_WEIGHT * (BALL_FLAT_MAX - flat)
    return ("red_ball" if evidence >= 0 else "red_cube"), min(1.0, 0.5 + abs(evidence) / 0.1)


def _components(masks: dict[str, np.ndarray], x0: int = 0, y0: int = 0):
    """Yield (colour, blob mask or None, offset, Blob) per blob worth considering; masks are cropped to the blob.

    The masks cover an image window whose top-left pixel is (x0, y0) of the image: edges are judged against the
    window's borders, and the Blob is given in image pixels (the offset of the mask stays in window pixels).

    The blob mask (uint8 0/255, the blob's box plus ``pad``) is built for red blobs, which ``identify`` needs, and
    for blobs with neighbours. An edge is untrusted when another object's pixel lies within 2 px of the blob and
    within 2 px of that edge's outer line; such pixels exist only when the blob's padded box holds more object
    pixels than the blob itself.
    """
    present = [(colour, mask, cv2.boundingRect(mask)) for colour, mask in masks.items()]
    present = [p for p in present if p[2][2] and p[2][3]]
    if not present:
        return
    any_object = present[0][1]  # one colour only (the usual frame): its mask is already every object pixel
    for k, (_, m, _) in enumerate(present[1:]):
        any_object = cv2.bitwise_or(any_object, m, dst=any_object if k else None)
    h, w = any_object.shape
    pad = 3  # px of context around a blob: the ring searched for neighbouring objects
    for colour, mask, (rx, ry, rw, rh) in present:  # label only the part of the image holding this colour
        rx, ry = max(rx - pad, 0), max(ry - pad, 0)
        rw, rh = min(rx + rw + 2 * pad, w) - rx, min(ry + rh + 2 * pad, h) - ry
        # 16-bit labels: OpenCV labels them on this thread; with 32-bit ones it wakes its thread pool, which
        # after a render takes longer than labelling the few hundred pixels of a typical crop.
        _, labels, stats, cents = cv2.connectedComponentsWithStatsWithAlgorithm(
            mask[ry:ry + rh, rx:rx + rw], 8, cv2.CV_16U, cv2.CCL_DEFAULT)
        for i, ((x, y, bw, bh, area), (cu, cv)) in enumerate(zip(stats.tolist(), cents.tolist())):
            if i == 0 or area < MIN_AREA:
                continue
            lx, ly = max(x - pad, 0), max(y - pad, 0)
            ox, oy = lx + rx, ly + ry
            x, y = x + rx, y + ry
            x1, y1 = x + bw - 1, y + bh - 1
            ex, ey = min(x1 + 1 + pad, w), min(y1 + 1 + pad, h)
            near = any_object[oy:ey, ox:ex]
            neighbours = cv2.countNonZero(near) > area  # else the padded box holds this blob's pixels only
            blob = None
            if colour == "red" or neighbours:
                blob = cv2.compare(labels[ly:ly + ey - oy, lx:lx + ex - ox], i, cv2.CMP_EQ)
            left, top, right, bottom = x > 0, y > 0, x1 < w - 1, y1 < h - 1
            if neighbours and (left or top or right or bottom):
                ring = cv2.bitwise_and(near, cv2.dilate(blob, _RING))  # blob and its neighbours ...
                qx, qy, qw, qh = cv2.boundingRect(cv2.bitwise_xor(ring, blob, dst=ring))  # ... less the blob
                if qw:  # ring pixels span columns ox+qx .. ox+qx+qw-1 and rows oy+qy .. oy+qy+qh-1
                    left = left and ox + qx > x + 1
                    top = top and oy + qy > y + 1
                    right = right and ox + qx + qw - 1 < x1 - 1
                    bottom = bottom and oy + qy + qh - 1 < y1 - 1
            yield colour, blob, (ox, oy), Blob(cu + rx + x0, cv + ry + y0, x + x0, y + y0,
                                               x1 + x0, y1 + y0, area, (left, top, right, bottom))


ROI_STRIDE = 4  # px: the coarse grid on which coloured pixels are first looked for
ROI_MARGIN = 12  # px around the coarse box: more than a grid cell plus every neighbourhood _components inspects


def _coarse_box(rgb: np.ndarray) -> tuple[int, int, int, int]:
    """Return the box (x, y, w, h) of the coloured pixels of the ``ROI_STRIDE`` grid, in grid cells.

    The grid is every ``ROI_STRIDE``-th row and column from (0, 0). Rendered images are bottom-up buffers seen
    through a negative row stride; reading the buffer in its own order and picking the grid by a nearest-neighbour
    resize avoids numpy's slow three-byte strided copy.
    """
    width = rgb.shape[1]
    rows = rgb[::ROI_STRIDE]  # grid rows, top first
    flipped = rgb.strides[0] < 0
    if flipped:
        rows = rows[::-1]  # the same rows, in memory order: positive stride, no copy
    if width % ROI_STRIDE == 0 and rows.strides[1] == 3 and rows.strides[2] == 1:  # column dx <- ROI_STRIDE * dx
        small = cv2.resize(rows, (width // ROI_STRIDE, rows.shape[0]), interpolation=cv2.INTER_NEAREST)
    else:
        small = np.ascontiguousarray(rows[:, ::ROI_STRIDE])
    hsv = cv2.cvtColor(small, cv2.COLOR_RGB2HSV)
    x, y, w, h = cv2.boundingRect(cv2.inRange(hsv, (0, SATURATION_MIN, VALUE_MIN), (180, 255, 255)))
    if flipped and h:
        y = rows.shape[0] - y - h
    return x, y, w, h


def locate(rgb: np.ndarray, camera: CameraLike, method: str = "ground") -> list[Detection]:
    """Return the arena objects found in ``rgb`` (HxWx3 uint8 RGB) seen by ``camera``, best score first.

    Coloured pixels are first found on a coarse grid (every ``ROI_STRIDE``-th pixel); the full-resolution work then
    runs only inside their bounding box plus ``ROI_MARGIN``. Every blob of at least ROI_STRIDE x ROI_STRIDE pixels
    has a grid sample, and the margin keeps every blob away from the window's edges unless it touches the image's.
    """
    validate(rgb, camera)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    x, y, w, h = _coarse_box(rgb)
    if w == 0 or h == 0:
        return []
    height, width = rgb.shape[:2]
    x0, y0 = max(x * ROI_STRIDE - ROI_MARGIN, 0), max(y * ROI_STRIDE - ROI_MARGIN, 0)
    x1 = min((x + w) * ROI_STRIDE + ROI_MARGIN, width)
    y1 = min((y + h) * ROI_STRIDE + ROI_MARGIN, height)
    return _locate_window(rgb[y0:y1, x0:x1], camera, method, x0, y0)


def _locate_window(rgb: np.ndarray, camera, method: str, x0: int = 0, y0: int = 0) -> list[Detection]:
    """``locate`` on the image window ``rgb`` whose top-left pixel is (x0, y0) of ``camera``'s image.

    Blobs are found and their edges judged in window pixels, then shifted to image pixels for placement.
    """
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    camera = geometry.as_pinhole(camera)
    out = []
    for colour, mask, (ox, oy), blob in _components(colour_masks(hsv), x0, y0):
        if colour == "red":  # the value channel of the blob's box, contiguous for the Sobel and mean
            value = cv2.extractChannel(hsv[oy:oy + mask.shape[0], ox:ox + mask.shape[1]], 2)
            label, shape_conf = identify(colour, value, mask, blob.whole, blob.area)
        else:
            label, shape_conf = identify(colour, None, mask, blob.whole, blob.area)
        p = localise.centre(camera, OBJECTS[label], blob, method)
        if p is None:
            continue
        size_conf = min(1.0, blob.area / 100.0)
        score = size_conf * shape_conf * (1.0 if blob.whole else 0.8)
        out.append(Detection(label, (blob.x0, blob.y0, blob.x1 + 1, blob.y1 + 1), round(score, 4),
                             math.dist(p, camera.position), geometry.bearing_deg(camera, p), p))
    out.sort(key=lambda d: -d.score)
    return out
