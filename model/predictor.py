"""The Python API labs import and the service calls (CONVENTIONS.md, "Files and interfaces").

    from model import Predictor
    p = Predictor.load()                      # the bundled HO-GCN
    p = Predictor.load(method="cahmp")        # any compared method, simple baselines included
    out = p.predict(human, object_keypoints, objects)

Inputs: human (N, 10, 21, 3) and object keypoints (N, 10, 12, 3), metres, Z up, 10 Hz, any
origin and heading; objects: N instance ids (`chair3`) or categories (`chair`). Outputs in the
same frame: human (N, 10, 21, 3), object_keypoints (N, 10, 12, 3) (Δ applied to the frame-K
keypoints), delta (N, 10, 6) and moving (N, 10) probabilities.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from capture.geometry import apply_delta
from capture.objects import NUM_KEYPOINTS
from capture.skeleton import NUM_JOINTS
from descriptors import cache
from model.methods import Method, build, parse_method
from model.prepare import category_indices, observed_inputs

CHECKPOINTS = Path(__file__).with_name("checkpoints")
OBSERVED = 10


@dataclass(frozen=True)
class Prediction:
    human: np.ndarray  # (N, 10, 21, 3)
    object_keypoints: np.ndarray  # (N, 10, 12, 3)
    delta: np.ndarray  # (N, 10, 6)
    moving: np.ndarray  # (N, 10)

    def __getitem__(self, key: str) -> np.ndarray:
        return getattr(self, key)

    def keys(self) -> tuple[str, ...]:
        return ("human", "object_keypoints", "delta", "moving")


def check_inputs(human, object_keypoints, objects) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate, naming the field and the value; returns arrays and category indices."""
    human = np.asarray(human, dtype=np.float64)
    keypoints = np.asarray(object_keypoints, dtype=np.float64)
    if human.ndim != 4 or human.shape[1:] != (OBSERVED, NUM_JOINTS, 3):
        raise ValueError(
            f"human must have shape (N, {OBSERVED}, {NUM_JOINTS}, 3), got {human.shape}"
        )
    if keypoints.shape != (len(human), OBSERVED, NUM_KEYPOINTS, 3):
        raise ValueError(
            f"object_keypoints must have shape ({len(human)}, {OBSERVED}, {NUM_KEYPOINTS}, 3), got {keypoints.shape}"
        )
    objects = [objects] if isinstance(objects, str) else list(objects)
    if len(objects) != len(human):
        raise ValueError(f"objects has {len(objects)} entries for {len(human)} windows")
    for name, a in (("human", human), ("object_keypoints", keypoints)):
        if not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(a))[0]
            raise ValueError(f"{name} holds {a[tuple(bad)]} at index {tuple(int(i) for i in bad)}")
    return human, keypoints, category_indices(objects)


class Predictor:
    """One method, ready to predict. Build with `Predictor.load`."""

    def __init__(
        self,
        method: Method,
        model: torch.nn.Module | None = None,
        info: dict | None = None,
        run=None,
    ) -> None:
        from model.runtime import TorchRunner

        self.method = method
        self.model = model  # the eager module (training, benchmarks); predictions use self.run
        self.info = info or {}
        self.run = run if run is not None or model is None else TorchRunner(model)

    @property
    def backend(self) -> str:
        return self.run.backend.value if self.run is not None else "numpy"

    @classmethod
    def load(
        cls,
        method: str | Method = Method.HOGCN,
        checkpoint: str | Path | None = None,
        backend: str = "auto",
        threads: int = 0,
    ) -> "Predictor":
        """`backend`: "auto" (ONNX Runtime where installed, the fastest path), "onnx" or "torch"
        (eager PyTorch); model.runtime checks ONNX against eager when it loads."""
        from model.runtime import Backend, runner
        from model.train import load_checkpoint

        backend = Backend(backend)

        method = parse_method(method) if isinstance(method, str) else method
        if not method.learned:
            return cls(method, None, {"name": method.value})
        path = Path(checkpoint) if checkpoint is not None else CHECKPOINTS / f"{method.value}.pt"
        doc = load_checkpoint(path)
        if doc["method"] != method.value:
            raise ValueError(
                f"checkpoint {path} holds method {doc['method']!r}, not {method.value!r}"
            )
        descriptors = cache.load()
        if doc.get("descriptor_hash") != descriptors.hash:
            raise ValueError(
                f"checkpoint {path} was trained with descriptors {doc.get('descriptor_hash')!r}, "
                f"but the cache holds {descriptors.hash!r}: retrain, or rebuild the matching cache"
            )
        model, _ = build(method, descriptors, doc["model_config"])
        model.load_state_dict(doc["state_dict"])
        model.eval()
        run = runner(model, backend, threads)
        info = {"name": method.value, "checkpoint": str(path), "epoch": doc.get("epoch"),
                "data_hash": doc.get("data_hash"), "descriptor_hash": doc.get("descriptor_hash"),
                "val_metrics": doc.get("val_metrics"), "backend": run.backend.value,
                "hold_out": (doc.get("train_config") or {}).get("hold_out", ""),
                "split": (doc.get("train_config") or {}).get("split", "take")}  # fmt: skip
        return cls(method, model, info, run)

    @torch.inference_mode()
    def predict(self, human, object_keypoints, objects) -> Prediction:
        human, keypoints, category = check_inputs(human, object_keypoints, objects)
        if self.model is None:
            from model.simple import predict_simple

            out = predict_simple(self.method.value, human, keypoints)
            return Prediction(out["human"], apply_delta(keypoints[:, -1:].repeat(10, 1), out["delta"]),
                              out["delta"], out["moving"])  # fmt: skip
        h_in, k_in, frame = observed_inputs(human, keypoints)
        out = self.run(h_in, k_in, torch.from_numpy(category))
        human_out = frame.to_world(out["human"].double().numpy())
        delta = frame.delta_to_world(out["delta"].double().numpy())
        moving = torch.sigmoid(out["moving_logit"]).double().numpy()
        kp_out = apply_delta(keypoints[:, -1:].repeat(10, 1), delta)
        return Prediction(human_out, kp_out, delta, moving)
