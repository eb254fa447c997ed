"""The fast path: Predictor.load() runs ONNX Runtime, and it predicts what eager PyTorch does
(well under the 1 mm of MPJPE it may add) for every bundled learned method."""

import numpy as np
import pytest

from model import Predictor
from model.methods import Method
from model.predictor import CHECKPOINTS
from model.runtime import Backend, OnnxRunner, probe_inputs, runner


@pytest.fixture(scope="module")
def real_windows(paper_sample_path):
    from capture.importers.paper import import_paper
    from capture.windows import take_windows

    (take,) = import_paper(paper_sample_path)
    w = take_windows(take)
    return w["human"][:, :10], w["keypoints"][:, :10]


def test_the_default_is_onnx():
    p = Predictor.load()
    assert p.backend == "onnx" and p.info["backend"] == "onnx"
    assert Predictor.load(backend="torch").backend == "torch"
    assert Predictor.load("zero-velocity").backend == "numpy"
    with pytest.raises(ValueError, match="warp"):
        Predictor.load(backend="warp")


@pytest.mark.parametrize(
    "method", [m for m in Method if m.learned and (CHECKPOINTS / f"{m.value}.pt").is_file()]
)
def test_onnx_matches_eager_on_the_real_take(method, real_windows):
    human, kp = real_windows
    objects = ["table1"] * len(human)
    fast = Predictor.load(method).predict(human, kp, objects)
    eager = Predictor.load(method, backend="torch").predict(human, kp, objects)
    added_h = np.linalg.norm(fast.human - eager.human, axis=-1).mean() * 1e3
    added_o = np.linalg.norm(fast.object_keypoints - eager.object_keypoints, axis=-1).mean() * 1e3
    assert added_h < 0.01 and added_o < 0.01, (added_h, added_o)  # mm; the limit is 1 mm
    assert np.abs(fast.moving - eager.moving).max() < 1e-4


def test_a_wrong_export_fails_at_load(monkeypatch):
    """The probe check: an exported graph that disagrees with eager is refused."""
    model = Predictor.load(backend="torch").model
    real_run = OnnxRunner.__call__

    def off_by_a_centimetre(self, *a):
        out = real_run(self, *a)
        out["human"] = out["human"] + 0.01
        return out

    monkeypatch.setattr(OnnxRunner, "__call__", off_by_a_centimetre)
    with pytest.raises(RuntimeError, match="differs from eager"):
        runner(model, Backend.ONNX)


def test_probe_inputs_cover_every_category():
    _, _, category = probe_inputs(6)
    assert sorted(category.tolist()) == list(range(6))
