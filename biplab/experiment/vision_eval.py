"""Score ``locate`` on rendered scenes against the simulator's ground truth.

``python -m biplab.experiment.vision_eval --scenes N --seed S [--width W --height H] [--json]``. It composes the
simulator (which gives the ground truth) with vision, so it lives with the composer; ``biplab.vision`` never imports
the simulator.
Scenes: the task places the objects and randomises the light (``randomize_lighting=True``) at every reset; a
scene generator seeded from ``--seed`` then moves some objects into view (some cut by the image border, some
behind others) and empties every fifth frame by moving every object behind the robot.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

import biplab.sim as sim
from biplab import cli
from biplab.sim import camera as sim_camera
from biplab.sim.walk_to_object import OBJECT_LABELS
from biplab.vision import detect, geometry

MIN_VISIBLE_PX = 100  # objects with fewer visible pixels are "don't care": neither missed nor false
EMPTY_EVERY = 5  # every fifth scene has no object in view
GEOM_TYPE = 5  # mjOBJ_GEOM in the segmentation render


@dataclasses.dataclass(frozen=True)
class Frame:
    """One scored frame: per object truth and the detections matched to it."""

    visible_px: dict  # label -> visible pixel count
    matches: list  # (true label, detection, true position, true range, true bearing) per matched detection
    false_detections: int
    empty: bool


def score_frame(detections, seg: np.ndarray, geom_ids: dict, truth: dict, camera) -> Frame:
    """Match detections to objects by the segmentation pixels inside their boxes and return the scored frame."""
    masks = {lab: (seg[:, :, 0] == gid) & (seg[:, :, 1] == GEOM_TYPE) for lab, gid in geom_ids.items()}
    visible = {lab: int(m.sum()) for lab, m in masks.items()}
    matches, false, taken = [], 0, set()
    for det in detections:
        x0, y0, x1, y1 = det.bbox
        inside = {lab: int(m[y0:y1, x0:x1].sum()) for lab, m in masks.items()}
        best = max(inside, key=inside.get)
        if inside[best] == 0 or best in taken:
            false += 1  # nothing there, or a second detection of an object already found
            continue
        taken.add(best)
        p = truth[best]
        rng = float(np.linalg.norm(p - camera.position))
        matches.append((best, det, p, rng, geometry.bearing_deg(camera, p)))
    return Frame(visible, matches, false, not any(v > 0 for v in visible.values()))


def summarise(frames: list[Frame], locate_s: float, render_s: float) -> dict:
    """Return the report's metrics over ``frames`` and the total ``locate`` and render times (s)."""
    n_true = sum(v >= MIN_VISIBLE_PX for f in frames for v in f.visible_px.values())
    hits = [(lab, d, p, r, b) for f in frames for (lab, d, p, r, b) in f.matches
            if f.visible_px[lab] >= MIN_VISIBLE_PX]
    cared = len(hits) + sum(f.false_detections for f in frames)
    pos = np.array([np.linalg.norm(np.array(d.position_world) - p) for _, d, p, _, _ in hits]) if hits else None
    rel = np.array([abs(d.range_m - r) / r for _, d, _, r, _ in hits]) if hits else None
    bear = np.array([abs(math.remainder(d.bearing_deg - b, 360.0)) for _, d, _, _, b in hits]) if hits else None
    empties = [f for f in frames if f.empty]
    q = lambda a, k: float(np.percentile(a, k)) if a is not None else float("nan")  # noqa: E731
    return {
        "frames": len(frames),
        "objects_with_100px": n_true,
        "precision": len(hits) / cared if cared else 1.0,
        "recall": len(hits) / n_true if n_true else 1.0,
        "label_accuracy": float(np.mean([lab == d.label for lab, d, *_ in hits])) if hits else 1.0,
        "position_error_median_m": q(pos, 50),
        "position_error_p95_m": q(pos, 95),
        "range_rel_error_median": q(rel, 50),
        "range_rel_error_p95": q(rel, 95),
        "bearing_error_median_deg": q(bear, 50),
        "false_detections_per_empty_frame": (sum(f.false_detections for f in empties) / len(empties)
                                             if empties else 0.0),
        "empty_frames": len(empties),
        "locate_fps": len(frames) / locate_s if locate_s > 0 else float("inf"),
        "render_fps": len(frames) / render_s if render_s > 0 else float("inf"),
    }


def _arrange(physics, labels, rng: np.random.Generator, index: int) -> None:
    """Move objects for scene ``index``: empty every fifth frame, else some objects into the camera's view."""
    if index % EMPTY_EVERY == EMPTY_EVERY - 1:
        for i, lab in enumerate(labels):
            physics.set_object_position(lab, (-4.0 - i, 3.0 * i - 4.5))  # behind the robot
        return
    for lab in labels:
        if rng.random() < 0.6:
            r = rng.uniform(1.4, 6.0)
            a = math.radians(rng.uniform(-36.0, 36.0))  # the horizontal half-fov is 38.7 deg at 4:3
            physics.set_object_position(lab, (r * math.cos(a), r * math.sin(a)))


def run(scenes: int, seed: int, width: int = 320, height: int = 240, method: str = "ground") -> dict:
    """Render ``scenes`` scenes from ``seed`` and return the summary metrics of ``locate`` on them."""
    sim_camera.check_resolution(width, height)
    env = sim.load(seed=seed, randomize_lighting=True)
    rng = np.random.default_rng(seed)
    frames, locate_s, render_s = [], 0.0, 0.0
    for k in range(scenes):
        env.reset()
        physics = env.physics
        _arrange(physics, OBJECT_LABELS, rng, k)
        physics.forward()
        t0 = time.perf_counter()
        rgb, cam = sim_camera.render(physics, width, height)
        t1 = time.perf_counter()
        dets = detect.locate(rgb, cam, method=method)
        t2 = time.perf_counter()
        render_s += t1 - t0
        locate_s += t2 - t1
        seg, _ = sim_camera.render(physics, width, height, segmentation=True)
        ids = {lab: physics.model.name2id(lab, "geom") for lab in OBJECT_LABELS}
        frames.append(score_frame(dets, seg, ids, physics.object_positions(), cam))
    return summarise(frames, locate_s, render_s)


def main(argv=None) -> int:
    """Run the evaluation from the command line and print the metrics (``--json``: one JSON object)."""
    parser = cli.ArgumentParser(prog="python -m biplab.experiment.vision_eval", description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=100, help="number of rendered scenes")
    parser.add_argument("--seed", type=int, default=0, help="root seed of placement and lighting")
    parser.add_argument("--width", type=int, default=320, help="image width px")
    parser.add_argument("--height", type=int, default=240, help="image height px")
    parser.add_argument("--method", choices=detect.METHODS, default="ground", help="range method")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if args.scenes < 1:
        parser.error(f"--scenes must be >= 1, got {args.scenes}")
    if args.seed < 0:
        parser.error(f"--seed must be >= 0, got {args.seed}")
    for name in ("width", "height"):
        if getattr(args, name) < 16:
            parser.error(f"--{name} must be >= 16 px, got {getattr(args, name)}")
    result = run(args.scenes, args.seed, args.width, args.height, args.method)
    cli.print_result(result, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
