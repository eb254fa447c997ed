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
    # Asked for the fastest path, not ONNX by name: eager PyTorch, and a warning that says why.
    with pytest.warns(UserWarning, match=r"running HOGCN in eager PyTorch: .*differs from eager"):
        run = runner(model, Backend.AUTO)
    assert run.backend is Backend.TORCH


def test_probe_inputs_cover_every_category():
    _, _, category = probe_inputs(6)
    assert sorted(category.tolist()) == list(range(6))


def _validation_set(n: int):
    """Probe inputs with futures that keep still: a Prepared as `model.train` validates on."""
    import torch

    from model.prepare import Prepared

    human, keypoints, category = probe_inputs(n)
    still = {"human": human[:, :, -1:].permute(0, 2, 3, 1).expand(n, 10, 21, 3).contiguous(),
             "keypoints": keypoints[:, :, -1:].permute(0, 2, 3, 1).expand(n, 10, 12, 3).contiguous()}  # fmt: skip
    return Prepared(
        human_in=human,
        keypoints_in=keypoints,
        human_out=still["human"],
        keypoints_out=still["keypoints"],
        delta=torch.zeros(n, 10, 6),
        moving=(torch.arange(n * 10).view(n, 10) % 3 == 0).float(),
        category=category,
        frame=None,
    )


def test_validation_runs_on_the_serving_path_with_eagers_losses(monkeypatch, capsys):
    """Training validates a graph network in ONNX Runtime, on an export of its weights as they
    are: the losses are eager's within rounding; CAHMP validates eagerly; a failed export check
    falls back to eager, said, rather than stopping a run."""
    import torch

    from model.train import evaluate_loss, validation_runner

    data = _validation_set(300)  # a batch of 256 and a remainder
    cpu = torch.device("cpu")

    def backend(model) -> str:
        run = validation_runner(model, cpu)
        run.close()
        return run.backend.value

    for method in ("hogcn", "hogcn-nodesc"):
        model = Predictor.load(method, backend="torch").model
        assert backend(model) == "onnx"
        fast, eager = (evaluate_loss(model, data, cpu, backend=b) for b in ("onnx", "torch"))
        assert fast.keys() == eager.keys() and eager["loss"] > 0
        for k in eager:
            assert abs(fast[k] - eager[k]) <= 1e-6 * max(1.0, abs(eager[k])), (method, k)
    assert backend(Predictor.load("cahmp", backend="torch").model) == "torch"

    model = Predictor.load(backend="torch").model
    monkeypatch.setattr(
        OnnxRunner, "_check_against", lambda self, ref: (_ for _ in ()).throw(RuntimeError("off"))
    )
    assert backend(model) == "torch"
    assert "validation in eager PyTorch: off" in capsys.readouterr().out
