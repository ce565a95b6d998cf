"""biplab.vision: pure functions from an RGB image and a camera model to located, identified arena objects."""

from biplab.vision.detect import Detection, locate, validate
from biplab.vision.geometry import OBJECTS, CameraLike, ObjectSpec

__all__ = ["Detection", "locate", "validate", "OBJECTS", "CameraLike", "ObjectSpec"]
