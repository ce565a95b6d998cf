"""The walker's goal from the torso camera: render (at a fixed rate or at each planned step), locate the target by
label, remember it.

Frames are rendered every ``1 / rate_hz`` s of simulated time (the scripted vision walk's 5 Hz), not every
physics step, or, with ``on_plan`` (the experiment's default, ``ExperimentConfig.vision_frames = "step"``), once
for each step the walker plans: the walker reads its goal only when it plans a step (``Walker.plans_next``), so a
frame between two plans steers nothing (a quasi-static step lasts 3-10 s; at 2 Hz, 6-20 frames a step). The
target's world position is the median of its last few detections; it is remembered when the
object leaves the view (it does on the final approach: the camera looks 15 deg down and sees the floor from about
1.2 m ahead). Until the target
has been seen, the walker is asked to search by turning in place. A reached target is moved on within a second, so
standing longer than ``give_up_s`` in front of the remembered position means the estimate was wrong (another object
taken for the target): it is forgotten and the search starts again.

With ``max_roll_deg`` set, a frame whose camera is rolled further than that (the image's horizontal axis tilted
from the floor's: the 10-DOF toe-out gait rolls the torso by 15-25 deg each way, and the located positions then
stray by 0.1-0.16 m against 0.01-0.06 upright) adds to the target's estimate only while there is none yet. With
``edge_gate`` the same holds for a detection whose box touches the image's border: on the final approach the object
sinks out of the frame's bottom, and a silhouette cut there is placed from its top edge alone (on the 10-DOF walk
0.07-0.09 m short at 1.7-2 m, against 0.01 whole: the stops in front of the target then fell 0.51-0.53 m away).
Such an untrusted detection only starts an estimate, which the first trusted one replaces (a 2-pixel sliver at the
frame's side placed seed 203's target 0.3 m off, and the median with one good detection still 0.14 m off: the
robot stopped 0.26 m from the target and touched it).

The other objects it has seen are remembered too, each where it was last located (``obstacles``: what the toe-out
walker steers around; they stay where they are when the target moves, and are forgotten when the arena is laid
anew after a fall). The arena keeps its objects at least 0.8 m apart (``walk_to_object``), so an object located within
``same_object_m`` of the target's estimate is the target under another label (a red ball whose silhouette the frame's
edge cuts is told from the red cube by shading alone, and may be taken for it): it is neither remembered as that
object nor steered around. With ``relabel`` (the experiment's), that holds only for a view no clearer than the
target's: an object at the estimate seen whole (its box clear of the border) with a higher score than every target
detection behind the estimate means that the estimate was that object, taken for the target from afar; the
estimate is forgotten and the search starts again (in the default runs at 41a3655 the red ball, labelled red_cube
10-18 m away, drew the robot across the arena, where it stood beside the ball and kicked it while searching: the
execution falls of seeds 1, 5 and 9).

With ``keep_clearer`` (the experiment's), an estimate is held against fainter views elsewhere: a target-labelled
detection farther than ``same_object_m`` from a trusted estimate, with a score no higher than the best of the
detections behind it, does not add to it. The estimate is the median of the last three detections, so two frames of
a far, small blob taken for the target moved it: on the default run's seed 4 at 0500041 (100-stride execution,
stride 59) the robot stood 0.35 m from the red cube, the target, sunk below the camera's view, while two frames of
the red ball 17.5 m off, labelled red_cube, carried the estimate there; turning toward it, the robot kicked the cube
and fell. A clearer view elsewhere still adds (the estimate made from afar was the wrong object), and a wrong
estimate is still given up by standing at it (``give_up_s``) or by ``relabel``.
"""

from __future__ import annotations

import collections

import numpy as np

from biplab.experiment.config import ExperimentConfig
from biplab.sim import camera as sim_camera
from biplab.vision import locate

DEFAULT_RATE_HZ = ExperimentConfig.vision_rate_hz  # the experiment's (2 Hz); the scripted vision walk uses 5 Hz
DEFAULT_WIDTH, DEFAULT_HEIGHT = 320, 240
SAME_OBJECT_M = 0.4  # half the arena's least spacing of two objects (0.8 m): nearer the target is the target


def touches_border(bbox, width: int, height: int) -> bool:
    """Whether a detection's box (x0, y0, x1, y1, inclusive-exclusive) reaches the edge of a width x height image."""
    x0, y0, x1, y1 = bbox
    return x0 <= 0 or y0 <= 0 or x1 >= width or y1 >= height


def camera_roll_deg(camera) -> float:
    """Return how far the camera's image x axis (``rotation``'s first column) tilts out of the horizontal (deg)."""
    x_axis = np.asarray(camera.rotation)[:, 0]
    return float(np.degrees(np.arcsin(min(1.0, abs(x_axis[2]) / np.linalg.norm(x_axis)))))


class VisionGoal:
    """Callable ``(physics, walker) -> goal xy or None`` for ``biplab.sim.walk.run``."""

    # The latest frame (only recorders look at it) and the median of ``_recent`` (recomputed when it changes).
    CHECKPOINT_SKIP = ("last_image", "last_camera", "_median")
    # A checkpoint restores an instance's own attributes only: one skipped above, or written before an attribute
    # existed, falls back to these (the rule off, as the run that wrote it ran).
    _median = None
    _provisional = False
    _best_score = 0.0
    relabel = False
    keep_clearer = False

    def __init__(self, rate_hz: float = DEFAULT_RATE_HZ, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                 memory: int = 3, give_up_s: float = 3.0, max_roll_deg: float | None = None,
                 on_plan: bool = False, edge_gate: bool = False, same_object_m: float = SAME_OBJECT_M,
                 relabel: bool = False, keep_clearer: bool = False) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
        sim_camera.check_resolution(width, height)
        self.period_s = 1.0 / rate_hz
        self.on_plan = on_plan  # a frame whenever the walker plans a step (then rate_hz is not used)
        self._last_frame_s = -1.0  # simulated time of the latest frame
        self.give_up_s = give_up_s
        self.max_roll_deg = max_roll_deg
        self.edge_gate = edge_gate  # a box touching the image's border only starts an estimate
        self.same_object_m = same_object_m
        self.relabel = relabel  # a clearer view of another object at the estimate forgets the estimate
        self.keep_clearer = keep_clearer  # a fainter target detection elsewhere leaves a trusted estimate as it is
        self._best_score = 0.0  # the highest score of the target detections in _recent
        self._standing_since: float | None = None
        self.width, self.height = width, height
        self._recent: collections.deque = collections.deque(maxlen=memory)
        self._median: np.ndarray | None = None  # np.median of _recent; None after any change to it
        self._provisional = False  # _recent holds one untrusted detection only (see reset)
        self._next_frame_s = 0.0
        self.frames = 0
        self.detections: list = []  # (sim time, Detection) of the target, for inspection
        self.last_frame: list = []  # every Detection of the latest frame (all labels)
        self.last_image = None  # the latest frame (H, W, 3 uint8) and its camera model, for recorders
        self.last_camera = None
        self.seen: dict = {}  # label -> floor position (xy) where it was last located

    def reset(self) -> None:
        """Forget the target's position (it has been moved)."""
        self._forget()
        self._provisional = False  # the estimate rests on an untrusted detection only (rolled, or cut by the border)
        self._next_frame_s = 0.0
        self._last_frame_s = -1.0
        self._standing_since = None

    def _due(self, now: float, walker) -> bool:
        """Whether this tick renders a frame: the walker is about to plan (``on_plan``), or the period is up."""
        return walker.plans_next if self.on_plan else now >= self._next_frame_s

    def __call__(self, physics, walker) -> np.ndarray | None:
        now = physics.data.time
        if now < self._last_frame_s:  # simulated time went back: the episode was reset
            self.reset()
            self.seen.clear()  # the arena was laid anew
        if walker.standing and self._recent:
            self._standing_since = now if self._standing_since is None else self._standing_since
            if now - self._standing_since > self.give_up_s:  # nothing was reached here: a wrong estimate
                self._forget()
                self._standing_since = None
        else:
            self._standing_since = None
        if self._due(now, walker):
            self._next_frame_s, self._last_frame_s = now + self.period_s, now
            rgb, cam = sim_camera.render(physics, self.width, self.height)
            self.frames += 1
            self.last_image, self.last_camera = rgb, cam
            label = physics.target_label()  # the robot knows what it looks for, not where it is
            self.last_frame = locate(rgb, cam)
            estimate = self._estimate()
            for detection in self.last_frame:
                xy = np.asarray(detection.position_world[:2], float)
                if detection.label != label and self._overrules(detection, xy, estimate):
                    self._forget()  # the estimate was this object, taken for the target
                    estimate = None
                if detection.label == label or not self._is_target(xy, estimate):
                    self.seen[detection.label] = xy
            seen = [d for d in self.last_frame if d.label == label and not self._fainter_elsewhere(d, estimate)]
            trusted = bool(seen) and self._trusted(seen[0], cam)
            if seen and (trusted or not self._recent):
                if trusted and self._provisional:
                    self._forget()  # the first trusted detection replaces the estimate an untrusted one began
                self._provisional = not trusted
                self._recent.append(seen[0].position_world[:2])
                self._best_score = max(self._best_score, float(seen[0].score))
                self._median = None
                self.detections.append((now, seen[0]))
        if not self._recent:
            walker.search = True
            return None
        walker.search = False
        return self._estimate().copy()

    def _forget(self) -> None:
        """Drop the target's estimate (the detections behind it)."""
        self._recent.clear()
        self._median = None
        self._best_score = 0.0

    def _overrules(self, detection, xy: np.ndarray, estimate: np.ndarray | None) -> bool:
        """With ``relabel``: whether a detection of another label at the target's estimate is a clearer view
        (whole, a higher score than the target's detections behind it) than those that made it."""
        return (self.relabel and self._is_target(xy, estimate)
                and not touches_border(detection.bbox, self.width, self.height)
                and float(detection.score) > self._best_score)

    def _fainter_elsewhere(self, detection, estimate: np.ndarray | None) -> bool:
        """With ``keep_clearer``: whether a target detection lies farther than ``same_object_m`` from a trusted
        estimate and scores no higher than the detections behind it (so leaves the estimate as it is)."""
        if not self.keep_clearer or estimate is None or self._provisional:
            return False
        xy = np.asarray(detection.position_world[:2], float)
        return (not self._is_target(xy, estimate)
                and float(detection.score) <= self._best_score)

    def _estimate(self) -> np.ndarray | None:
        """The target's position (xy): the median of ``_recent``, None while there is none."""
        if not self._recent:
            return None
        if self._median is None:  # the estimate changes only with _recent (at most once a frame)
            self._median = np.median(np.array(self._recent), axis=0)
        return self._median

    def _trusted(self, detection, cam) -> bool:
        """Whether a target detection may add to an existing estimate: the camera not rolled past ``max_roll_deg``
        and, with ``edge_gate``, the box clear of the image's border."""
        if self.max_roll_deg is not None and camera_roll_deg(cam) > self.max_roll_deg:
            return False
        return not (self.edge_gate and touches_border(detection.bbox, self.width, self.height))

    def _is_target(self, xy: np.ndarray, estimate: np.ndarray | None) -> bool:
        """Whether a position lies within ``same_object_m`` of the target's estimate (so is the target)."""
        return estimate is not None and float(np.hypot(*(xy - estimate))) < self.same_object_m

    def obstacles(self, physics, walker) -> list:
        """Return where the objects other than the target were last seen (xy), leaving out any within
        ``same_object_m`` of the target's estimate (the target under another label): ``walk.run``'s
        ``obstacles_fn``."""
        target = physics.target_label()  # the robot knows what it looks for, not where anything is
        estimate = self._estimate()
        return [xy for label, xy in self.seen.items() if label != target and not self._is_target(xy, estimate)]
