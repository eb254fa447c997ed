"""`hogcn probe`: each probe changes the observed person only, in the way its name says."""

import json
import subprocess
import sys

import numpy as np
import pytest

from capture.skeleton import HIP
from model import Predictor
from model.probe import LEGS, PROBES, UPPER, probe, probed_humans


@pytest.fixture(scope="module")
def real_windows(paper_sample_path):
    from capture.importers.paper import import_paper
    from capture.windows import take_windows

    (take,) = import_paper(paper_sample_path)
    return take_windows(take)


def test_probes_change_the_person_as_named(real_windows):
    human, kp = real_windows["human"][:, :10], real_windows["keypoints"][:, :10]
    p = probed_humans(human, kp)
    assert set(p) == set(PROBES)
    for h in p.values():
        assert h.shape == human.shape
        np.testing.assert_allclose(h[:, -1], human[:, -1], atol=1e-6)  # frame K is kept
    path = kp.mean(2) - kp[:, -1:].mean(2)  # the object's centre about frame K
    np.testing.assert_allclose(
        p["carried"] - human[:, -1:], np.repeat(path[:, :, None], 21, 2), atol=1e-6
    )
    np.testing.assert_allclose(np.ptp(p["frozen"], axis=1), 0.0)
    np.testing.assert_allclose(p["hip-locked"][:, :, HIP] - human[:, -1:, HIP], path, atol=1e-6)
    for name, rigid in (("rigid-legs", LEGS), ("rigid-upper", UPPER)):
        kept = [j for j in range(21) if j not in rigid]
        np.testing.assert_array_equal(p[name][:, :, kept], human[:, :, kept])
        about_hip = p[name][:, :, rigid] - p[name][:, :, HIP : HIP + 1]
        np.testing.assert_allclose(np.ptp(about_hip, axis=1), 0.0, atol=1e-6)


def test_a_method_that_ignores_the_person_is_unmoved(real_windows):
    r = probe(Predictor.load("constant-velocity"), real_windows, ["table1"] * 18)
    # The released take: the table moves steadily from window 10 on, ~0.45 m in each second.
    assert r["windows"] == list(range(10, 18))
    assert np.all((r["true_mm"] > 400) & (r["true_mm"] < 470))
    for name in PROBES:
        np.testing.assert_array_equal(r["predicted_mm"][name], r["predicted_mm"]["observed"])


def test_the_command_prints_one_json_document():
    out = subprocess.run(
        [sys.executable, "-m", "hogcn", "probe", "--method", "hogcn", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    (take,) = doc["takes"].values()
    assert doc["method"] == "hogcn" and set(take["predicted_mm"]) == set(PROBES)
    assert take["windows"] == list(range(10, 18))
    assert all(0 <= v < 2000 for k in PROBES for v in take["predicted_mm"][k])
