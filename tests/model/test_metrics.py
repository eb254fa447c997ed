"""The paper's metrics on cases whose answer is known by hand."""

import numpy as np
import pytest

from capture.geometry import apply_delta, axis_angle_to_matrix, matrix_to_axis_angle
from model.metrics import METRICS, bootstrap_ci, errors, prediction_errors, summarize

N = 4


def truth(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    keypoints_K = rng.normal(0.0, 0.4, (N, 12, 3))
    delta = np.concatenate(
        [rng.normal(0.0, 0.3, (N, 10, 3)), rng.normal(0.0, 0.5, (N, 10, 3))], axis=-1
    )
    return {
        "true_human": rng.normal(0.0, 0.5, (N, 10, 21, 3)),
        "true_delta": delta,
        "keypoints_K": keypoints_K,
        "true_keypoints": apply_delta(keypoints_K[:, None], delta),
    }


def test_prediction_errors_split_whole_windows_at_frame_K():
    """`prediction_errors` reads the observed frames' last as frame K and the rest as the truth."""
    from types import SimpleNamespace

    t, rng = truth(), np.random.default_rng(1)
    observed_h, observed_k = (
        rng.normal(0.0, 0.5, (N, 9, 21, 3)),
        rng.normal(0.0, 0.4, (N, 9, 12, 3)),
    )
    human = np.concatenate([observed_h, np.full((N, 1, 21, 3), 0.1), t["true_human"]], 1)
    keypoints = np.concatenate([observed_k, t["keypoints_K"][:, None], t["true_keypoints"]], 1)
    pred = SimpleNamespace(human=t["true_human"] + 0.01, delta=t["true_delta"])
    got = prediction_errors(pred, human, keypoints, t["true_delta"])
    want = errors(pred_human=pred.human, pred_delta=pred.delta, **t)
    for name in METRICS:
        np.testing.assert_array_equal(got[name], want[name])


def test_identical_prediction_gives_zeros():
    t = truth()
    err = errors(pred_human=t["true_human"], pred_delta=t["true_delta"], **t)
    assert set(err) == set(METRICS)
    for name, e in err.items():
        assert e.shape == (N, 10), name
        np.testing.assert_allclose(e, 0.0, atol=1e-6, err_msg=name)


def test_translation_error_of_3_cm():
    t = truth()
    pred_delta = t["true_delta"].copy()
    pred_delta[..., :3] += np.array([0.0, 0.018, -0.024])  # 3 cm, neither axis-aligned
    err = errors(pred_human=t["true_human"], pred_delta=pred_delta, **t)
    np.testing.assert_allclose(err["trans_mm"], 30.0, rtol=1e-9)
    np.testing.assert_allclose(err["mpjpe_o_mm"], 30.0, rtol=1e-9)
    np.testing.assert_allclose(err["rot_mrad"], 0.0, atol=1e-6)
    np.testing.assert_allclose(err["mpjpe_h_mm"], 0.0, atol=1e-9)


def test_rotation_error_of_a_tenth_of_a_radian_about_z():
    t = truth()
    R_true = axis_angle_to_matrix(t["true_delta"][..., 3:])
    R_err = axis_angle_to_matrix(np.array([0.0, 0.0, 0.1]))
    pred_delta = t["true_delta"].copy()
    pred_delta[..., 3:] = matrix_to_axis_angle(R_err @ R_true)
    err = errors(pred_human=t["true_human"], pred_delta=pred_delta, **t)
    np.testing.assert_allclose(err["rot_mrad"], 100.0, rtol=1e-7)
    np.testing.assert_allclose(err["trans_mm"], 0.0, atol=1e-9)
    assert np.all(err["mpjpe_o_mm"] > 0.0)


def test_joint_error_is_the_mean_distance():
    t = truth()
    pred_human = t["true_human"].copy()
    pred_human[:, :, :7, 2] += 0.021  # 7 of 21 joints off by 21 mm: a mean of 7 mm
    err = errors(pred_human=pred_human, pred_delta=t["true_delta"], **t)
    np.testing.assert_allclose(err["mpjpe_h_mm"], 7.0, rtol=1e-9)


def test_bad_shapes_are_rejected_by_name():
    t = truth()
    with pytest.raises(ValueError, match="pred_delta"):
        errors(pred_human=t["true_human"], pred_delta=t["true_delta"][..., :3], **t)
    with pytest.raises(ValueError, match="true_keypoints"):
        errors(
            pred_human=t["true_human"],
            pred_delta=t["true_delta"],
            **{**t, "true_keypoints": t["true_keypoints"][:, :9]},
        )


def test_summarize_short_long_mean():
    err = np.tile(np.arange(10, dtype=float), (3, 1))
    err[1] += 3.0  # per frame means 1, 2, …, 10
    s = summarize(err)
    np.testing.assert_allclose(s["per_frame"], np.arange(10) + 1.0)
    assert s["short"] == pytest.approx(3.0)  # frames 0–4: 1 … 5
    assert s["long"] == pytest.approx(8.0)  # frames 5–9: 6 … 10
    assert s["mean"] == pytest.approx(5.5)
    with pytest.raises(ValueError, match="err"):
        summarize(err[:, :5])


def test_bootstrap_ci_contains_the_mean_and_narrows_with_more_data():
    rng = np.random.default_rng(1)
    small = rng.exponential(100.0, 50)
    large = rng.exponential(100.0, 5000)
    lo_s, hi_s = bootstrap_ci(small)
    lo_l, hi_l = bootstrap_ci(large)
    assert lo_s < small.mean() < hi_s
    assert lo_l < large.mean() < hi_l
    assert hi_l - lo_l < (hi_s - lo_s) / 5  # width ∝ 1/√N: 10× narrower
    assert bootstrap_ci(small, seed=3) == bootstrap_ci(small, seed=3)
    lo_90, hi_90 = bootstrap_ci(small, level=0.9)
    assert lo_s <= lo_90 and hi_90 <= hi_s
    with pytest.raises(ValueError, match="values"):
        bootstrap_ci(np.zeros((3, 2)))
