"""locate on a few rendered scenes against the simulator's ground truth, and the evaluate command line."""

import json
import subprocess
import sys

from biplab.experiment import vision_eval as evaluate


def test_rendered_scenes_meet_the_accuracy_targets():
    result = evaluate.run(scenes=10, seed=3)
    assert result["empty_frames"] == 2 and result["false_detections_per_empty_frame"] == 0
    assert result["objects_with_100px"] >= 10
    assert result["precision"] >= 0.99 and result["recall"] >= 0.9 and result["label_accuracy"] >= 0.9
    assert result["range_rel_error_median"] <= 0.03 and result["bearing_error_median_deg"] <= 0.5


def test_cli_json_and_bad_arguments():
    out = subprocess.run([sys.executable, "-m", "biplab.experiment.vision_eval", "--scenes", "2", "--seed", "5",
                          "--json"], capture_output=True, text=True, check=True)
    keys = {"precision", "recall", "label_accuracy", "position_error_median_m", "position_error_p95_m",
            "range_rel_error_median", "range_rel_error_p95", "bearing_error_median_deg",
            "false_detections_per_empty_frame", "locate_fps", "render_fps"}
    assert keys <= set(json.loads(out.stdout))
    for bad in (["--scenes", "0"], ["--scenes", "x"], ["--width", "4"], ["--bogus"]):
        res = subprocess.run([sys.executable, "-m", "biplab.experiment.vision_eval", *bad], capture_output=True, text=True)
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, (bad, res.stderr)
