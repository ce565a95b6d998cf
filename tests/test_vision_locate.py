"""locate on synthetic OpenCV drawings with known geometry, bad inputs and an empty frame."""

import ast
import math
import pathlib

import cv2
import numpy as np
import pytest

from biplab.sim.camera import CameraModel
from biplab.vision import OBJECTS, Detection, locate

W, H = 320, 240
FY = (H / 2) / math.tan(math.radians(30))


def level_camera(height=0.6):
    """A camera at (0, 0, height) looking along world +x, level (image up = +z, right = -y)."""
    rot = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns: x_cam, y_cam, z_cam
    return CameraModel(FY, FY, (W - 1) / 2, (H - 1) / 2, W, H, np.array([0.0, 0.0, height]), rot)


def draw(label, centre_world, cam, colour):
    img = np.full((H, W, 3), 120, np.uint8)
    u, v, depth = cam.project(np.array(centre_world))[0]
    r = FY * 0.1 / depth
    if label == "red_ball":
        for k in range(8):  # shaded like a lit sphere: brightest in the middle (a flat disc reads as a cube face)
            shade = tuple(int(c * (0.6 + 0.05 * k)) for c in colour)
            cv2.circle(img, (round(u * 16), round(v * 16)), round(r * 16 * (1 - k / 8)), shade, -1, shift=4)
    else:
        pts = np.array([[u - r, v - r], [u + r, v - r], [u + r, v + r], [u - r, v + r]]) * 16
        cv2.fillConvexPoly(img, pts.round().astype(np.int32), colour, cv2.LINE_8, shift=4)
    return img


@pytest.mark.parametrize("label,colour,xy", [("red_ball", (220, 25, 25), (3.0, 0.5)),
                                             ("blue_cube", (25, 60, 220), (2.5, -0.7)),
                                             ("red_cube", (220, 25, 25), (4.0, 0.0))])
def test_synthetic_object_is_labelled_and_placed(label, colour, xy):
    cam = level_camera()
    truth = np.array([*xy, OBJECTS[label].centre_height])
    (det,) = locate(draw(label, truth, cam, colour), cam)
    assert det.label == label
    assert np.linalg.norm(np.array(det.position_world) - truth) < 0.02 * np.linalg.norm(truth[:2])
    assert det.bearing_deg == pytest.approx(math.degrees(math.atan2(xy[1], xy[0])), abs=0.2)
    assert det.range_m == pytest.approx(np.linalg.norm(truth - cam.position), rel=0.02)


def test_empty_frame_has_no_detections():
    cam = level_camera()
    img = np.full((H, W, 3), 120, np.uint8)
    img[:100] = (200, 205, 215)  # pale sky
    assert locate(img, cam) == []


def test_object_cut_by_border_is_still_found_and_not_sized():
    cam = level_camera()
    truth = np.array([3.0, 2.25, 0.15])
    img = np.full((H, W, 3), 120, np.uint8)
    u, v, depth = cam.project(truth)[0]
    r, hh = FY * 0.08 / depth, FY * 0.15 / depth
    cv2.rectangle(img, (round(u - r), round(v - hh)), (round(u + r), round(v + hh)), (25, 165, 50), -1)
    dets = locate(img, cam)
    assert [d.label for d in dets] == ["green_cylinder"] and dets[0].bbox[0] == 0
    assert np.linalg.norm(np.array(dets[0].position_world[:2]) - truth[:2]) < 0.15


@pytest.mark.parametrize("image,match", [
    (np.zeros((H, W, 3), np.float32), "dtype uint8"),
    (np.zeros((H, W), np.uint8), r"shape \(H, W, 3\)"),
    (np.zeros((H, W, 4), np.uint8), r"shape \(H, W, 3\)"),
    (np.zeros((0, 0, 3), np.uint8), "not be empty"),
    ([[0, 0, 0]], "numpy array"),
    (np.zeros((H // 2, W // 2, 3), np.uint8), "must match"),
])
def test_bad_input_raises_value_error(image, match):
    with pytest.raises(ValueError, match=match):
        locate(image, level_camera())


def test_bad_camera_and_method_raise_value_error():
    with pytest.raises(ValueError, match="attribute"):
        locate(np.zeros((H, W, 3), np.uint8), object())
    with pytest.raises(ValueError, match="method"):
        locate(np.zeros((H, W, 3), np.uint8), level_camera(), method="lidar")


def test_detection_validates_fields():
    with pytest.raises(ValueError, match="label"):
        Detection("cat", (0, 0, 1, 1), 1.0, 1.0, 0.0, (1.0, 0.0, 0.1))
    with pytest.raises(ValueError, match="score"):
        Detection("red_ball", (0, 0, 1, 1), 2.0, 1.0, 0.0, (1.0, 0.0, 0.1))


def test_vision_core_never_imports_the_simulator():
    vision = pathlib.Path(__file__).parents[1] / "biplab" / "vision"
    for path in vision.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert name.split(".")[0] in {"__future__", "dataclasses", "math", "typing", "numpy", "cv2",
                                              "biplab"}, f"{path.name} imports {name}"
                assert not name.startswith("biplab.") or name.startswith("biplab.vision"), f"{path.name}: {name}"


def test_pinhole_rays_and_projections_match_the_camera_model():
    """geometry.Pinhole does the camera maths in plain floats; it must agree with CameraModel's numpy version."""
    from biplab.vision import geometry

    rng = np.random.default_rng(1)
    for _ in range(20):
        rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        cam = CameraModel(FY, FY * 1.1, 150.0, 110.0, W, H, rng.normal(size=3), rot)
        pin = geometry.Pinhole(cam)
        u, v = rng.uniform(0, W), rng.uniform(0, H)
        assert pin.ray(u, v) == pytest.approx(cam.ray(u, v), abs=1e-12)
        point = cam.position + cam.ray(u, v) * rng.uniform(0.5, 8.0)
        assert pin.project(tuple(point)) == pytest.approx((u, v), abs=1e-8)
        assert geometry.depth_of(pin, point) == pytest.approx(cam.project(point)[0, 2], abs=1e-12)


def test_window_search_gives_the_same_detections_as_the_whole_frame():
    """locate works inside the coloured pixels' window; the full-frame pass must find exactly the same."""
    import biplab.sim as sim
    from biplab.sim import camera as sim_camera
    from biplab.vision import detect

    env = sim.load(seed=9)
    env.reset()
    rgb, cam = sim_camera.render(env.physics, 320, 240)
    windowed = detect.locate(rgb, cam)
    whole = detect._locate_window(rgb, cam, "ground")
    assert windowed and [(d.label, d.bbox) for d in windowed] == [(d.label, d.bbox) for d in whole]
    for a, b in zip(windowed, whole):
        assert a.position_world == pytest.approx(b.position_world, abs=1e-9)


def test_coarse_grid_is_the_same_for_any_memory_layout_and_width():
    """The coarse search reads bottom-up (negative row stride) buffers in memory order; it must see the same grid."""
    from biplab.vision import detect

    rng = np.random.default_rng(0)
    for _ in range(300):
        h, w = (int(n) for n in rng.integers(1, 40, size=2))
        img = np.full((h, w, 3), 120, np.uint8)
        y, x = int(rng.integers(0, h)), int(rng.integers(0, w))
        img[y:y + int(rng.integers(1, 6)), x:x + int(rng.integers(1, 6))] = (220, 20, 20)
        grid = cv2.cvtColor(np.ascontiguousarray(img[::4, ::4]), cv2.COLOR_RGB2HSV)
        want = cv2.boundingRect(cv2.inRange(grid, (0, 110, 35), (180, 255, 255)))
        for view in (img, np.ascontiguousarray(img[::-1])[::-1], img[:, ::-1][:, ::-1]):
            assert detect._coarse_box(view) == want, (h, w, view.strides)
