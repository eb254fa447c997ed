"""What in a take drives a method's object prediction (`hogcn probe`): the object's predicted
travel over the next second, window by window, with the observed person replaced in turn.

Every probe keeps the object's observed keypoints and changes only the person's 10 observed
frames (frame K is the last):

    observed     as captured
    carried      the frame-K pose carried along the object's path (no walking, no sway)
    frozen       the frame-K pose held still
    hip-locked   the hip moved along the object's path, the body's motion about the hip kept
    rigid-legs   thighs, shins, feet and toes moving rigidly with the hip, the rest as captured
    rigid-upper  trunk, head and arms moving rigidly with the hip, the rest as captured

On the paper's released take this shows that the learned methods read the real person's
walking body as "about to stop" (README, "Results").
"""

import numpy as np

from capture.skeleton import HIP, JOINT
from capture.windows import OBSERVED, SAMPLE_S, K

PROBES = ("observed", "carried", "frozen", "hip-locked", "rigid-legs", "rigid-upper")
LEGS = tuple(JOINT[f"{s}{j}"] for s in "LR" for j in ("Thigh", "Shin", "Foot", "Toe"))
ARMS = tuple(f"{s}{j}" for s in "LR" for j in ("Shoulder", "UArm", "FArm", "Hand"))
UPPER = tuple(JOINT[n] for n in ("Ab", "Chest", "Neck", "Head", *ARMS))
STEADY_MPS = 0.3  # windows whose object moves at least this fast at frame K


def probed_humans(human: np.ndarray, keypoints: np.ndarray) -> dict[str, np.ndarray]:
    """human (N, 10, 21, 3), keypoints (N, 10, 12, 3), observed frames → {probe: human}."""
    pose_K, hip = human[:, K : K + 1], human[:, :, HIP : HIP + 1]
    along = (keypoints.mean(2) - keypoints[:, K].mean(1)[:, None])[:, :, None]  # object's path
    about_hip = hip - hip[:, K : K + 1]

    def rigid(joints: tuple[int, ...]) -> np.ndarray:
        out = human.copy()
        out[:, :, joints] = pose_K[:, :, joints] + about_hip
        return out

    return {
        "observed": human,
        "carried": pose_K + along,
        "frozen": np.repeat(pose_K, OBSERVED, 1),
        "hip-locked": human - about_hip + along,
        "rigid-legs": rigid(LEGS),
        "rigid-upper": rigid(UPPER),
    }


def travel_mm(predictor, human, keypoints, objects) -> np.ndarray:
    """How far (mm) the method predicts the object's centre moves over the next second (N,)."""
    p = predictor.predict(human, keypoints, objects)
    start = keypoints[:, K].mean(1)
    return 1000 * np.linalg.norm(p.object_keypoints[:, -1].mean(1) - start, axis=-1)


def probe(predictor, windows: dict[str, np.ndarray], objects: list[str]) -> dict:
    """`windows` as `capture.windows.take_windows` gives them (20 frames). Only the windows in
    which the object moves steadily at frame K are probed (`STEADY_MPS`); returns their indices,
    the true travel and each probe's predicted travel (mm)."""
    human, kp = windows["human"], windows["keypoints"]
    centre = kp.mean(2)
    speed = np.linalg.norm(centre[:, K] - centre[:, K - 1], axis=-1) / SAMPLE_S
    idx = np.flatnonzero(speed >= STEADY_MPS)
    objects = [objects[i] for i in idx]
    h, k = human[idx, :OBSERVED], kp[idx, :OBSERVED]
    true = 1000 * np.linalg.norm(centre[idx, -1] - centre[idx, K], axis=-1)
    predicted = {
        name: travel_mm(predictor, hp, k, objects) for name, hp in probed_humans(h, k).items()
    }
    return {"windows": idx.tolist(), "true_mm": true, "predicted_mm": predicted}


def table(result: dict, method: str) -> str:
    """The probe as plain text: one row per window, one column per probe."""
    head = f"{'window':>6}  {'true':>6}  " + "  ".join(f"{p:>11}" for p in PROBES)
    rows = [f"{method}: object travel over the next second (mm), per probe", head]
    for i, w in enumerate(result["windows"]):
        cells = "  ".join(f"{result['predicted_mm'][p][i]:11.0f}" for p in PROBES)
        rows.append(f"{w:>6}  {result['true_mm'][i]:6.0f}  {cells}")
    means = "  ".join(f"{result['predicted_mm'][p].mean():11.0f}" for p in PROBES)
    rows.append(f"{'mean':>6}  {result['true_mm'].mean():6.0f}  {means}")
    return "\n".join(rows)
