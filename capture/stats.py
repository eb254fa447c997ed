"""Realism statistics of takes, synthetic and real alike (`hogcn data stats`).

Each statistic is one a reader can check against what a real capture shows: bones keep their
lengths, nothing sinks into the floor, palms stay on what they hold, planted feet do not skate,
joints move at human speeds, and objects do not move untouched.
"""

from dataclasses import dataclass

import numpy as np

from capture.objects import instance_model
from capture.skeleton import BONES, JOINT, JOINT_NAMES, bone_is_rigid, bone_lengths
from capture.take import Take

FOOT_JOINTS = (JOINT["LFoot"], JOINT["RFoot"])
SETTLE_S = (
    1.0  # after the hands let go, an object may still settle (rock back onto its feet) this long
)
PLANTED_SPEED = 0.15  # m/s: a foot slower than this, low on the floor, is planted
PLANTED_HEIGHT = 0.04  # m above its lowest height in the take
MIN_SWING_S = 0.1  # a foot moving faster than PLANTED_SPEED for less than this is jitter


@dataclass(frozen=True)
class Limits:
    """What the synthesizer is held to (tests/capture/test_synth.py)."""

    floor_m: float = -0.01
    palm_to_grasp_m: float = 0.03
    foot_skate_m: float = 0.02
    joint_speed_p99: float = 3.0  # m/s
    joint_speed_max: float = 8.0
    joint_accel_p99: float = 60.0  # m/s²
    untouched_motion_fraction: float = 0.01


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return list(zip(edges[::2], edges[1::2], strict=True))


def take_stats(take: Take) -> dict:
    """Per-take statistics (lengths in metres)."""
    v = take.valid
    skel = take.skeleton[v].astype(np.float64)
    fps = take.fps
    lengths = bone_lengths(skel)
    spread = lengths.max(0) - lengths.min(0)
    rigid = np.array([bone_is_rigid(p, c) for p, c in BONES])
    out = {
        "frames": take.num_frames,
        "duration_s": take.duration_s,
        "rigid_bone_spread_m": float(spread[rigid].max()),
        "rigid_bone_worst": "-".join(
            JOINT_NAMES[i] for i in BONES[int(np.argmax(np.where(rigid, spread, -1)))]
        ),
        "soft_bone_spread_m": float(spread[~rigid].max()),
        "lowest_joint_m": float(skel[..., 2].min()),
    }
    vel = np.diff(skel, axis=0) * fps
    acc = np.diff(skel, 2, axis=0) * fps * fps
    speed, accel = np.linalg.norm(vel, axis=-1), np.linalg.norm(acc, axis=-1)
    out |= {
        "joint_speed_p99": float(np.percentile(speed, 99)),
        "joint_speed_max": float(speed.max()),
        "joint_accel_p99": float(np.percentile(accel, 99)),
    }

    # Foot skating: how far an ankle slides horizontally while planted, per planted stretch.
    skates = []
    for j in FOOT_JOINTS:
        p = skel[:, j]
        s = np.r_[0.0, np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1) * fps]
        planted = (s < PLANTED_SPEED) & (p[:, 2] < p[:, 2].min() + PLANTED_HEIGHT)
        for a, b in _segments(planted):
            if b - a >= 3:
                seg = p[a:b, :2]
                skates.append(float(np.linalg.norm(seg - seg[0], axis=1).max()))
    out["foot_skate_max_m"] = max(skates, default=0.0)
    out["foot_skate_p95_m"] = float(np.percentile(skates, 95)) if skates else 0.0
    out["planted_stretches"] = len(skates)

    if take.meta.has_object:
        kp = take.object_keypoints[v].astype(np.float64)
        wrists = skel[:, [JOINT["LHand"], JOINT["RHand"]]]
        nearest = np.linalg.norm(kp[:, None, :, :] - wrists[:, :, None, :], axis=-1).min(
            -1
        )  # (T, 2)
        moving = take.moving[v].astype(bool)
        out["lowest_keypoint_m"] = float(kp[..., 2].min())
        out["wrist_to_keypoint_while_moving_m"] = (
            [float(np.percentile(nearest[moving], q)) for q in (5, 50, 95)]
            if moving.any()
            else None
        )
        out["moving_fraction"] = float(moving.mean())
        # The upper body against the pelvis while the object moves: gait sways the trunk and
        # head (the released take: 0.14 m/s); a body that rides its pelvis rigidly shows ~0.
        rel = skel[:, JOINT["Head"]] - skel[:, JOINT["Hip"]]
        rel_speed = np.linalg.norm(np.gradient(rel, axis=0), axis=-1) * fps
        out["head_against_hip_while_moving_mps"] = (
            float(rel_speed[moving].mean()) if moving.any() else None
        )
        out |= _gait_while_moving(skel, moving, fps)
        out["hip_speed_at_onset_mps"] = _hip_speed_at_onset(skel, moving, fps)
        if take.contact is not None:
            contact = take.contact[v].astype(bool)
            out |= _contact_stats(take, skel, kp, contact, fps)
    return out


def _gait_while_moving(skel: np.ndarray, moving: np.ndarray, fps: float) -> dict:
    """How the person steps while the object moves: each foot's swings (horizontal speed at
    least `PLANTED_SPEED`) that start and end within a moving stretch, and the fraction of the
    moving frames with both feet still (double support). The released take, a table pushed
    at 0.45 m/s, swings each foot for about 0.6 s with one foot almost always in the air."""
    if not moving.any():
        return {"swing_while_moving_s": None, "both_feet_still_while_moving": None}
    speed = np.linalg.norm(np.gradient(skel[:, FOOT_JOINTS, :2], axis=0), axis=-1) * fps  # (T, 2)
    swinging = np.zeros_like(speed, dtype=bool)
    for f in range(2):  # a capture's jitter crosses the threshold for a frame or two: not a swing
        for s, e in _segments(speed[:, f] >= PLANTED_SPEED):
            swinging[s:e, f] = e - s >= MIN_SWING_S * fps
    swings = []
    for a, b in _segments(moving):
        for f in range(2):
            inside = swinging[a:b, f]
            swings += [(e - s) / fps for s, e in _segments(inside) if s > 0 and e < b - a]
    return {
        "swing_while_moving_s": swings,
        "both_feet_still_while_moving": float((~swinging[moving]).all(1).mean()),
    }


ONSET_S = 0.3  # the stretch before the object first moves over which the hip's speed counts


def _hip_speed_at_onset(skel: np.ndarray, moving: np.ndarray, fps: float) -> float | None:
    """The hip's mean horizontal speed (m/s) over the `ONSET_S` before the object first moves
    for at least that long: about 0 for a person who stands and then pushes, and the walking
    speed for one who walks into the push without stopping (the released take: 0.4 m/s)."""
    n = round(ONSET_S * fps)
    starts = [a for a, b in _segments(moving) if b - a >= n and a >= n]
    if not starts:
        return None
    hip = skel[starts[0] - n : starts[0] + 1, JOINT["Hip"], :2]
    return float(np.linalg.norm(np.diff(hip, axis=0), axis=1).sum() / ONSET_S)


def _contact_stats(take: Take, skel, kp, contact, fps) -> dict:
    from capture.geometry import kabsch
    from capture.synth.body import palm_positions

    out = {}
    grasp_local = take.meta.extra.get("grasp_local")
    palm_m = take.meta.extra.get("palm_m")
    if grasp_local is not None and palm_m is not None:
        model = instance_model(take.meta.object).keypoints
        R, t = kabsch(np.broadcast_to(model, kp.shape), kp)
        grasp = np.einsum("tij,kj->tki", R, np.asarray(grasp_local)) + t[:, None, :]
        err = np.linalg.norm(palm_positions(skel, palm_m) - grasp, axis=-1)  # (T, 2)
        out["palm_to_grasp_max_m"] = float(err[contact].max()) if contact.any() else 0.0
        out["palm_to_grasp_p95_m"] = (
            float(np.percentile(err[contact], 95)) if contact.any() else 0.0
        )
    # The object moving with neither hand on it, beyond settling after a release.
    any_contact = contact.any(axis=1)
    since = np.full(len(any_contact), np.inf)
    last = -np.inf
    for i, c in enumerate(any_contact):
        if c:
            last = i
        since[i] = (i - last) / fps
    c = kp.mean(1)
    speed = np.r_[0.0, np.linalg.norm(np.diff(c, axis=0), axis=1) * fps]
    untouched = ~any_contact & (since > SETTLE_S)
    out["untouched_motion_fraction"] = float(
        ((speed > 0.02) & untouched).sum() / max(1, untouched.sum())
    )
    return out


def dataset_stats(takes: list[Take]) -> dict:
    """Aggregate over takes: the worst case of each limit, and distributions where they help."""
    per = [take_stats(t) for t in takes]

    def col(k):
        return [p[k] for p in per if p.get(k) is not None]

    durations = np.array(col("duration_s"))
    doc = {
        "takes": len(per),
        "duration_s": {"mean": float(durations.mean()), "std": float(durations.std())},
        "rigid_bone_spread_mm": 1000 * max(col("rigid_bone_spread_m")),
        "soft_bone_spread_mm": 1000 * max(col("soft_bone_spread_m")),
        "lowest_joint_mm": 1000 * min(col("lowest_joint_m")),
        "joint_speed_p99": float(np.median(col("joint_speed_p99"))),
        "joint_speed_max": max(col("joint_speed_max")),
        "joint_accel_p99": float(np.median(col("joint_accel_p99"))),
        "foot_skate_max_mm": 1000 * max(col("foot_skate_max_m")),
        "foot_skate_p95_mm": 1000 * float(np.median(col("foot_skate_p95_m"))),
    }
    if col("lowest_keypoint_m"):
        doc["lowest_keypoint_mm"] = 1000 * min(col("lowest_keypoint_m"))
        doc["moving_fraction"] = float(np.mean(col("moving_fraction")))
        if col("head_against_hip_while_moving_mps"):
            doc["head_against_hip_while_moving_mps"] = float(
                np.median(col("head_against_hip_while_moving_mps"))
            )
        swings = [s for per_take in col("swing_while_moving_s") for s in per_take]
        if swings:
            doc["swing_while_moving_s"] = [float(np.percentile(swings, q)) for q in (10, 50, 90)]
        if col("both_feet_still_while_moving"):
            doc["both_feet_still_while_moving"] = float(
                np.median(col("both_feet_still_while_moving"))
            )
        # Over the forward pushes (the released take is one): other actions start standing.
        onsets = [
            p["hip_speed_at_onset_mps"]
            for p, t in zip(per, takes, strict=True)
            if t.meta.action.startswith("push") and p.get("hip_speed_at_onset_mps") is not None
        ]
        if onsets:
            doc["push_hip_speed_at_onset_mps"] = [
                float(np.percentile(onsets, q)) for q in (10, 50, 90)
            ]
        w = np.array(col("wrist_to_keypoint_while_moving_m"))
        if len(w):
            doc["wrist_to_keypoint_while_moving_mm"] = [
                float(x) for x in 1000 * np.median(w, axis=0)
            ]
    if col("palm_to_grasp_max_m"):
        doc["palm_to_grasp_max_mm"] = 1000 * max(col("palm_to_grasp_max_m"))
        doc["palm_to_grasp_p95_mm"] = 1000 * float(np.median(col("palm_to_grasp_p95_m")))
    if col("untouched_motion_fraction"):
        doc["untouched_motion_fraction"] = max(col("untouched_motion_fraction"))
    return doc
