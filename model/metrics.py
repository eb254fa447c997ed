"""The paper's metrics (§V, CONVENTIONS.md "Metrics"), per window and future frame, in numpy.

- Trans. Err. ‖Δt̂ − Δt‖, mm
- Rot. Err. the geodesic angle of R̂ Rᵀ, 10⁻³ rad, with R̂, R from the rotation vectors Δr̂, Δr
- MPJPE-O the mean keypoint error, mm; predicted keypoints are Δ̂ applied to the frame-K
  keypoints (p̂ = ΔR̂ (p_K − c_K) + c_K + Δt̂), against the true future keypoints
- MPJPE-H the mean joint error, mm

Frames 0–4 of the future (0.1–0.5 s) are the paper's short term, 5–9 (0.6–1.0 s) its long term.

Shape:
    pred_human, true_human  (N, 10, 21, 3)  metres
    pred_delta, true_delta  (N, 10, 6)      translation (m), rotation vector (rad)
    keypoints_K             (N, 12, 3)      metres, the last observed frame
    true_keypoints          (N, 10, 12, 3)  metres
    → each error            (N, 10)
"""

import numpy as np

from capture.geometry import apply_delta, axis_angle_to_matrix, geodesic_distance
from capture.windows import OBSERVED

MM_PER_M = 1e3
MRAD_PER_RAD = 1e3
FUTURE = 10
SHORT_TERM = slice(0, 5)  # 0.1–0.5 s
LONG_TERM = slice(5, 10)  # 0.6–1.0 s
METRICS: tuple[str, ...] = ("trans_mm", "rot_mrad", "mpjpe_o_mm", "mpjpe_h_mm")


def _as(name: str, a: np.ndarray, shape: tuple[int | None, ...]) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    ok = a.ndim == len(shape) and all(
        s is None or s == d for s, d in zip(shape, a.shape, strict=True)
    )
    if not ok:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return a


def errors(
    *,
    pred_human: np.ndarray,
    pred_delta: np.ndarray,
    true_human: np.ndarray,
    true_delta: np.ndarray,
    keypoints_K: np.ndarray,
    true_keypoints: np.ndarray,
) -> dict[str, np.ndarray]:
    """The four errors of each window and future frame, (N, 10) each, keyed by `METRICS`."""
    ph = _as("pred_human", pred_human, (None, FUTURE, None, 3))
    th = _as("true_human", true_human, ph.shape)
    pd = _as("pred_delta", pred_delta, (len(ph), FUTURE, 6))
    td = _as("true_delta", true_delta, pd.shape)
    kK = _as("keypoints_K", keypoints_K, (len(ph), None, 3))
    tk = _as("true_keypoints", true_keypoints, (len(ph), FUTURE, kK.shape[1], 3))

    trans = np.linalg.norm(pd[..., :3] - td[..., :3], axis=-1)
    rot = geodesic_distance(axis_angle_to_matrix(pd[..., 3:]), axis_angle_to_matrix(td[..., 3:]))
    pred_keypoints = apply_delta(kK[:, None], pd)  # (N, 10, 12, 3)
    mpjpe_o = np.linalg.norm(pred_keypoints - tk, axis=-1).mean(-1)
    mpjpe_h = np.linalg.norm(ph - th, axis=-1).mean(-1)
    return {
        "trans_mm": trans * MM_PER_M,
        "rot_mrad": rot * MRAD_PER_RAD,
        "mpjpe_o_mm": mpjpe_o * MM_PER_M,
        "mpjpe_h_mm": mpjpe_h * MM_PER_M,
    }


def prediction_errors(
    prediction, human: np.ndarray, keypoints: np.ndarray, delta: np.ndarray
) -> dict[str, np.ndarray]:
    """`errors` of a prediction (`.human`, `.delta`, as `Predictor.predict` returns) against
    whole windows: human (N, 20, 21, 3) and keypoints (N, 20, 12, 3), whose first `OBSERVED`
    frames were observed, and the true delta (N, 10, 6)."""
    return errors(pred_human=prediction.human, pred_delta=prediction.delta,
                  true_human=human[:, OBSERVED:], true_delta=delta,
                  keypoints_K=keypoints[:, OBSERVED - 1],
                  true_keypoints=keypoints[:, OBSERVED:])  # fmt: skip


def summarize(err: np.ndarray) -> dict[str, float | list[float]]:
    """Per-frame means and the paper's short-term, long-term and overall means of (N, 10) errors."""
    e = _as("err", err, (None, FUTURE))
    if len(e) == 0:
        raise ValueError("err holds no windows")
    return {
        "per_frame": [float(x) for x in e.mean(0)],
        "short": float(e[:, SHORT_TERM].mean()),
        "long": float(e[:, LONG_TERM].mean()),
        "mean": float(e.mean()),
    }


def bootstrap_ci(
    values: np.ndarray, *, n_resamples: int = 1000, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean of values (N,)."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or len(v) == 0:
        raise ValueError(f"values must be a non-empty 1-D array, got shape {v.shape}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be positive, got {n_resamples}")
    rng = np.random.default_rng(seed)
    # In chunks, so that a test set of tens of thousands of windows never needs
    # n_resamples × N indices at once.
    chunk = max(1, 2_000_000 // len(v))
    means = np.concatenate(
        [
            v[rng.integers(0, len(v), size=(min(chunk, n_resamples - i), len(v)))].mean(1)
            for i in range(0, n_resamples, chunk)
        ]
    )
    alpha = (1.0 - level) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return float(low), float(high)
