"""`hogcn robot-demo`: a Panda holding a pushed box, predictive against reactive."""

import json
import subprocess
import sys


def test_robot_demo_reports_and_predicting_beats_reacting(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hogcn", "robot-demo", "--actions", "push_forward",
                          "--out", str(tmp_path), "--json"], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    (row,) = doc["actions"]
    assert row["action"] == "push_forward" and row["samples"] >= 10
    assert 0 < row["predictive_error_m"] < row["reactive_error_m"], row
    assert (tmp_path / "push_forward.png").stat().st_size > 10_000
