"""How a learned model runs at inference: eager PyTorch, or the same weights in ONNX Runtime.

Eager PyTorch spends most of a single window's time dispatching operators (a few ms); ONNX
Runtime runs the same graph in about half that (README, "Speed"). The model is exported in memory
when a `Predictor` loads, never written to disk, and its outputs are checked against eager on a
probe batch before it is used, so a wrong export is refused at load, not found in a prediction:
asked for by name ("onnx") it raises; under "auto" the model runs in eager PyTorch instead,
with a warning that says why.

Both backends take canonical inputs (model.prepare.observed_inputs) and return the model's
dict: human (N, 10, 21, 3), delta (N, 10, 6), moving_logit (N, 10), float32 tensors.
"""

import io
import warnings
from concurrent.futures import ThreadPoolExecutor
from enum import StrEnum
from functools import partial

import numpy as np
import torch
from torch import nn

INPUTS = ("human_in", "keypoints_in", "category")
OUTPUTS = ("human", "delta", "moving_logit")
# The largest difference from eager allowed at load: metres (human joints) or metres/radians (Δ).
# A joint within 5e-4 m in each coordinate is within 0.87 mm, under the 1 mm of MPJPE the fast
# path may add (a recurrent model's ten steps in float32 reach 1.4e-4 on the probe batch's
# random clouds, and their moving logit 1.1e-3); the moving logit, a change in probability of
# at most 1.25e-3.
PROBE_TOLERANCE = {"human": 5e-4, "delta": 1e-4, "moving_logit": 5e-3}
SINGLE_THREAD_MAX = 4  # batches up to this size run on the calling thread
POOLED_MAX = 64  # batches up to this size run in one call on all cores
CHUNK = 8  # larger ones: chunks of this many windows, one per core (README, "Speed")


class Backend(StrEnum):
    AUTO = "auto"  # onnx where onnxruntime is installed, else torch
    TORCH = "torch"
    ONNX = "onnx"


class _Outputs(nn.Module):
    """The model with positional inputs and a tuple of outputs, the form ONNX export traces."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, human, keypoints, category):
        out = self.model(human, keypoints, None, category)
        return tuple(out[k] for k in OUTPUTS)


class TorchRunner:
    backend = Backend.TORCH

    def __init__(self, model: nn.Module) -> None:
        self.model = model.eval()

    @torch.inference_mode()
    def __call__(self, human, keypoints, category) -> dict[str, torch.Tensor]:
        return self.model(human, keypoints, None, category)

    def close(self) -> None:
        pass


class OnnxRunner:
    backend = Backend.ONNX

    def __init__(self, model: nn.Module, threads: int = 0) -> None:
        import onnxruntime as ort

        wrapped = _Outputs(model).eval()  # eval on the wrapper: export restores its mode after
        human, keypoints, category = probe_inputs(2)
        buffer = io.BytesIO()
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the TorchScript exporter announces its deprecation
            torch.onnx.export(
                wrapped,
                (human, keypoints, category),
                buffer,
                input_names=list(INPUTS),
                output_names=list(OUTPUTS),
                dynamic_axes={n: {0: "n"} for n in (*INPUTS, *OUTPUTS)},
                opset_version=17,
                dynamo=False,
            )
        # Two sessions of the same graph. A few windows run fastest on the calling thread alone
        # (no pool to wake); a batch runs on all cores, and a large one is cut into chunks of
        # CHUNK windows that run side by side, one single-threaded call per core (ONNX Runtime
        # releases the GIL), which keeps each chunk in cache (README, "Speed"). Batches up to
        # POOLED_MAX stay in one call: the service's batches are of that size, and chunking
        # them dropped more frames at 64 streams (`hogcn bench server`).
        self.threads = threads or torch.get_num_threads()
        self.single = self._session(ort, buffer.getvalue(), 1)
        self.session = (
            self._session(ort, buffer.getvalue(), self.threads) if self.threads > 1 else self.single
        )
        self.pool = ThreadPoolExecutor(self.threads, "onnx") if self.threads > 1 else None
        # A model that ignores an input (C-TE and CAHMP see no category) exports without it.
        self.inputs = [i.name for i in self.session.get_inputs()]
        self.onnx_bytes = len(buffer.getvalue())
        self._check_against(TorchRunner(model))

    def __call__(self, human, keypoints, category) -> dict[str, torch.Tensor]:
        feed = {
            "human_in": np.ascontiguousarray(human.numpy(), dtype=np.float32),
            "keypoints_in": np.ascontiguousarray(keypoints.numpy(), dtype=np.float32),
            "category": np.ascontiguousarray(category.numpy(), dtype=np.int64),
        }
        feed = {k: feed[k] for k in self.inputs}
        n = len(human)
        if n <= SINGLE_THREAD_MAX:
            out = self.single.run(None, feed)
        elif n <= POOLED_MAX:
            out = self.session.run(None, feed)
        else:
            chunks = [{k: v[i : i + CHUNK] for k, v in feed.items()} for i in range(0, n, CHUNK)]
            parts = (self.pool.map if self.pool else map)(partial(self.single.run, None), chunks)
            out = [np.concatenate(p) for p in zip(*parts, strict=True)]
        return {k: torch.from_numpy(v) for k, v in zip(OUTPUTS, out, strict=True)}

    def close(self) -> None:
        """Stops the side-by-side pool; the sessions go with the runner."""
        if self.pool is not None:
            self.pool.shutdown()

    @staticmethod
    def _session(ort, graph: bytes, threads: int):
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.log_severity_level = 3
        return ort.InferenceSession(graph, options, providers=["CPUExecutionProvider"])

    def _check_against(self, reference: TorchRunner) -> None:
        for n in (1, 6, POOLED_MAX + CHUNK + 3):  # each session, and uneven chunks
            self._check_batch(reference, n)

    def _check_batch(self, reference: TorchRunner, n: int) -> None:
        inputs = probe_inputs(n)
        want, got = reference(*inputs), self(*inputs)
        for k in OUTPUTS:
            err = float((want[k] - got[k]).abs().max())
            if not err <= PROBE_TOLERANCE[k]:
                raise RuntimeError(
                    f"ONNX Runtime's {k} differs from eager PyTorch by {err:.2e} on the probe "
                    f"batch of {n} (allowed {PROBE_TOLERANCE[k]:.0e}); load with backend='torch'"
                )


def probe_inputs(n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A fixed, plausible canonical batch: a standing pose-like cloud and a nearby object, every
    category once (so the per-category graphs are all exercised)."""
    g = torch.Generator().manual_seed(0)
    human = torch.randn(n, 3, 10, 21, generator=g) * 0.3 + torch.tensor([0, 0, 1.0])[:, None, None]
    keypoints = (
        torch.randn(n, 3, 10, 12, generator=g) * 0.3 + torch.tensor([0.6, 0, 0.5])[:, None, None]
    )
    return human, keypoints, torch.arange(n) % 6


def onnx_available() -> bool:
    try:
        import onnx  # noqa: F401  (the exporter needs it)
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


def resolve(backend: Backend | str = Backend.AUTO) -> Backend:
    """The backend `backend` names: AUTO is ONNX where ONNX Runtime is installed, else TORCH."""
    backend = Backend(backend)
    if backend is Backend.AUTO:
        return Backend.ONNX if onnx_available() else Backend.TORCH
    return backend


def runner(model: nn.Module, backend: Backend | str = Backend.AUTO, threads: int = 0):
    """A callable (human, keypoints, category) → outputs for `model`, on the asked backend:
    under AUTO, eager PyTorch where the export fails its check against eager (a warning)."""
    if resolve(backend) is Backend.ONNX:
        try:
            return OnnxRunner(model, threads)
        except RuntimeError as e:  # the probe check
            if Backend(backend) is Backend.ONNX:
                raise
            warnings.warn(f"running {type(model).__name__} in eager PyTorch: {e}", stacklevel=2)
    return TorchRunner(model)
