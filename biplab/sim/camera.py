"""The torso camera: the one place that calls ``physics.render``.

``render`` returns the RGB image and a plain ``CameraModel`` (pinhole intrinsics plus the camera's world pose at
render time), so that vision needs no access to the simulator. Rendering runs on the CPU (EGL on Mesa llvmpipe),
so shadows and reflections are off by default: they cost 3-4x and vision does not need them. Each physics keeps its
``dm_control.mujoco.Camera`` (a scene and buffers) from one frame to the next, as ``physics.render`` would build
afresh each frame: the same calls, the same pixels, a quarter less CPU a frame.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np
from dm_control.mujoco import engine

CAMERA_NAME = "torso_camera"
MIN_RESOLUTION = 16  # px
FAST_FLAGS = {"shadow": False, "reflection": False}
KEPT_CAMERAS = 4  # the cameras kept (the latest used): a session renders one, vision_eval two
_cameras: collections.OrderedDict = collections.OrderedDict()  # key -> (physics, model, engine.Camera)


@dataclasses.dataclass(frozen=True)
class CameraModel:
    """A pinhole camera: intrinsics in pixels and the world pose at render time.

    ``rotation`` maps camera coordinates to world coordinates; its columns are the camera's x (image right),
    y (image up) and z (backward) axes in the world, as in MuJoCo (the camera looks along its -z).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    position: np.ndarray  # (3,) world metres
    rotation: np.ndarray  # (3, 3)

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """Return pixel coordinates (N, 2: u right, v down) and depth along the view axis (N,) as (N, 3)."""
        pts = np.atleast_2d(np.asarray(points_world, dtype=float)) - self.position
        cam = pts @ self.rotation  # world -> camera: R^T p, row-wise
        depth = -cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.cx + self.fx * cam[:, 0] / depth
            v = self.cy - self.fy * cam[:, 1] / depth
        return np.column_stack([u, v, depth])

    def ray(self, u: float, v: float) -> np.ndarray:
        """Return the unit world-frame direction of the ray through pixel (u, v)."""
        d_cam = np.array([(u - self.cx) / self.fx, -(v - self.cy) / self.fy, -1.0])
        d = self.rotation @ d_cam
        return d / np.linalg.norm(d)


def check_resolution(width: int, height: int) -> None:
    """Raise ValueError naming the parameter when a resolution is unusable."""
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, (int, np.integer)) or value < MIN_RESOLUTION:
            raise ValueError(f"{name} must be an integer >= {MIN_RESOLUTION} px, got {value!r}")


def camera_model(physics, width: int, height: int, camera: str = CAMERA_NAME) -> CameraModel:
    """Return the camera model of ``camera`` for an image of ``width`` x ``height`` at the current state."""
    cam_id = physics.model.name2id(camera, "camera")
    fovy = math.radians(float(physics.model.cam_fovy[cam_id]))
    fy = (height / 2.0) / math.tan(fovy / 2.0)
    return CameraModel(fx=fy, fy=fy, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=int(width),
                       height=int(height), position=physics.data.cam_xpos[cam_id].copy(),
                       rotation=physics.data.cam_xmat[cam_id].reshape(3, 3).copy())


def render(physics, width: int = 320, height: int = 240, camera: str = CAMERA_NAME, fast: bool = True,
           segmentation: bool = False):
    """Render ``camera`` and return ``(image, camera_model)``.

    The image is HxWx3 uint8 RGB, or with ``segmentation=True`` HxWx2 int32 (geom id, object type) per pixel.
    """
    check_resolution(width, height)
    model = camera_model(physics, width, height, camera)
    renderer = _camera(physics, width, height, camera, segmentation)
    if segmentation:
        image = renderer.render(segmentation=True)
    else:
        image = renderer.render(render_flag_overrides=dict(FAST_FLAGS) if fast else None)
    return image.copy(), model  # a view of the camera's buffer, which the next frame overwrites


def _camera(physics, width: int, height: int, camera: str, segmentation: bool) -> engine.Camera:
    """The kept ``engine.Camera`` of ``physics`` for this view (a new one for a new physics or a reloaded model).

    Entries hold their physics and model, so an identity check (not an id that a freed object's successor could
    reuse) tells whether an entry is this physics' with its present model."""
    key = (id(physics), camera, width, height, segmentation)
    entry = _cameras.get(key)
    if entry is None or entry[0] is not physics or entry[1] is not physics.model.ptr:
        entry = (physics, physics.model.ptr, engine.Camera(physics, height, width, camera_id=camera))
        _cameras[key] = entry
        while len(_cameras) > KEPT_CAMERAS:
            _cameras.popitem(last=False)
    _cameras.move_to_end(key)
    return entry[2]
