"""``python -m biplab.bench`` on a tiny budget: it runs end to end and reports every figure as a positive number."""

import json
import subprocess
import sys


def test_bench_reports_the_ratios():
    out = subprocess.run([sys.executable, "-m", "biplab.bench", "--strides", "1", "--rounds", "1",
                          "--naive-batches", "1", "--no-memory", "--json"], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    for key in ("duckdb_over_none", "rerun_over_none", "both_over_none", "ours_over_naive_records_per_s"):
        assert result[key] > 0, key
    assert result["ours_records_per_s"] > result["naive_records_per_s"]
