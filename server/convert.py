"""The caller's axes and units ↔ the model's (metres, Z up), for windows and predictions."""

import numpy as np

from capture.geometry import yup_to_zup, zup_to_yup

SCALE = {"m": 1.0, "mm": 1000.0}  # caller units per metre


def to_model(points: np.ndarray, up_axis: str, units: str) -> np.ndarray:
    """(…, 3) positions in the caller's frame → metres, Z up."""
    p = np.asarray(points, dtype=np.float64) / SCALE[units]
    return yup_to_zup(p) if up_axis == "y" else p


def from_model(points: np.ndarray, up_axis: str, units: str) -> np.ndarray:
    """(…, 3) metres, Z up → the caller's frame."""
    p = zup_to_yup(points) if up_axis == "y" else np.asarray(points, dtype=np.float64)
    return p * SCALE[units]


def delta_from_model(delta: np.ndarray, up_axis: str, units: str) -> np.ndarray:
    """(…, 6) Δ (translation m, axis-angle rad), Z up → the caller's axes; translation in the
    caller's units, rotation in radians (an axis-angle vector turns with the axes)."""
    t, r = delta[..., :3], delta[..., 3:]
    if up_axis == "y":
        t, r = zup_to_yup(t), zup_to_yup(r)
    return np.concatenate([np.asarray(t) * SCALE[units], r], axis=-1)
