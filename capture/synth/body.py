"""The person: stepping feet, a leaning and crouching torso, and arms and legs by inverse
kinematics, posed frame by frame from where the hips go and where the palms must be.

Every limb bone keeps its length exactly (two-bone IK, rigid offsets); the spine and shoulder
girdle bend, as Motive's solved skeletons do. A planted foot does not move at all; a stepping
foot lifts in an arc and lands where the hips will be.

Shape: T frames; positions (T, 3) or (T, 2, 3) for left, right; the skeleton (T, 21, 3).
"""

from dataclasses import dataclass

import numpy as np

from capture.skeleton import JOINT, NUM_JOINTS
from capture.synth.actors import BoneLengths

UP = np.array([0.0, 0.0, 1.0])
TOE_HEIGHT_M = 0.02  # the Toe joint (ball of the foot) above the floor when the foot is flat


def heading_axes(heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward and left unit vectors (T, 3) for headings (T,) in radians about +z."""
    c, s = np.cos(heading), np.sin(heading)
    z = np.zeros_like(c)
    return np.stack([c, s, z], -1), np.stack([-s, c, z], -1)


def two_bone_ik(
    root: np.ndarray, target: np.ndarray, l1: float, l2: float, pole: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Middle joint and end point (…, 3) of a two-bone chain from root towards target, bending
    towards `pole`. Lengths are kept exactly; an unreachable target leaves the chain pointing
    at it, short of it."""
    d_vec = target - root
    d = np.linalg.norm(d_vec, axis=-1, keepdims=True)
    axis = d_vec / np.maximum(d, 1e-9)
    reach = np.clip(d, abs(l1 - l2) + 1e-4, (l1 + l2) * (1 - 1e-4))
    x = (l1 * l1 - l2 * l2 + reach * reach) / (2 * reach)  # along the axis, from the root
    r = np.sqrt(np.maximum(l1 * l1 - x * x, 0.0))
    bend = pole - (pole * axis).sum(-1, keepdims=True) * axis
    bend /= np.maximum(np.linalg.norm(bend, axis=-1, keepdims=True), 1e-9)
    mid = root + x * axis + r * bend
    return mid, root + reach * axis


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u * u)


def running_max(x: np.ndarray, half_width: int) -> np.ndarray:
    """Maximum over a window of ±half_width frames along axis 0: smoothing what it returns
    keeps a peak's height, where smoothing the raw signal would shave it."""
    pad = np.concatenate([np.repeat(x[:1], half_width, 0), x, np.repeat(x[-1:], half_width, 0)])
    return np.max(np.stack([pad[i : i + len(x)] for i in range(2 * half_width + 1)]), axis=0)


def smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian smoothing along axis 0, edges held (no wrap, no decay)."""
    if sigma_frames <= 0:
        return x
    r = int(np.ceil(3 * sigma_frames))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_frames) ** 2)
    k /= k.sum()
    pad = np.concatenate([np.repeat(x[:1], r, 0), x, np.repeat(x[-1:], r, 0)])
    out = np.zeros_like(x, dtype=np.float64)
    for i, w in enumerate(k):
        out += w * pad[i : i + len(x)]
    return out


@dataclass(frozen=True)
class Gait:
    step_s: float = (
        0.5  # one foot's swing (40 % of the walk clip's 1.27 s cycle, capture.synth.gait)
    )
    lift_m: float = 0.07  # swing height at mid-step
    trigger_m: float = 0.09  # a foot steps once it is this far from where it should be
    trigger_rad: float = np.radians(20.0)
    max_step_m: float = 0.75


@dataclass(frozen=True)
class Feet:
    ankle: np.ndarray  # (T, 2, 3)
    toe: np.ndarray  # (T, 2, 3)
    yaw: np.ndarray  # (T, 2)
    planted: np.ndarray  # (T, 2) bool


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def plan_feet(
    hip_xy: np.ndarray, heading: np.ndarray, bones: BoneLengths, fps: float, gait: Gait = Gait()
) -> Feet:
    """Place the feet under moving hips: planted until they lag, then one step at a time."""
    T = len(hip_xy)
    _, left = heading_axes(heading)
    half = bones.pelvis_half_width + 0.04
    desired = np.stack(
        [hip_xy + half * left[:, :2], hip_xy - half * left[:, :2]], axis=1
    )  # (T, 2, 2)
    n_step = max(2, round(gait.step_s * fps))
    ahead = round(1.5 * n_step)

    pos = np.empty((T, 2, 2))
    yaw = np.empty((T, 2))
    lift = np.zeros((T, 2))
    planted = np.ones((T, 2), dtype=bool)
    cur_pos, cur_yaw = desired[0].copy(), np.array([heading[0], heading[0]])
    swing = None  # (foot, start frame, start pos, end pos, start yaw, end yaw)
    last = 1
    for t in range(T):
        if swing is None:
            look = min(T - 1, t + ahead)
            err = np.linalg.norm(cur_pos - desired[look], axis=1)
            yaw_err = np.abs(_wrap(heading[look] - cur_yaw))
            need = (err > gait.trigger_m) | (yaw_err > gait.trigger_rad)
            if need.any():
                # Alternate feet unless only one needs to move.
                foot = 1 - last if need[1 - last] or not need[last] else last
                goal = desired[look, foot]
                step = goal - cur_pos[foot]
                length = np.linalg.norm(step)
                if length > gait.max_step_m:
                    goal = cur_pos[foot] + step * (gait.max_step_m / length)
                # A foot far behind hurries (a quicker, shorter swing).
                n = n_step if length < 0.3 else max(2, round(0.75 * n_step))
                swing = (
                    n,
                    foot,
                    t,
                    cur_pos[foot].copy(),
                    goal,
                    cur_yaw[foot],
                    cur_yaw[foot] + _wrap(heading[look] - cur_yaw[foot]),
                )
                last = foot
        if swing is not None:
            n, foot, t0, p0, p1, y0, y1 = swing
            u = (t - t0 + 1) / n
            s = minimum_jerk(u)
            cur_pos[foot] = p0 + s * (p1 - p0)
            cur_yaw[foot] = y0 + s * (y1 - y0)
            # A bump with zero velocity at lift-off and touch-down (a sine would jolt the foot).
            uu = min(u, 1.0)
            lift[t, foot] = gait.lift_m * 64.0 * uu**3 * (1.0 - uu) ** 3
            planted[t, foot] = False
            if u >= 1.0:
                swing = None
        pos[t], yaw[t] = cur_pos, cur_yaw

    ankle = np.concatenate([pos, (bones.ankle_height + lift)[..., None]], axis=-1)
    drop = bones.ankle_height - TOE_HEIGHT_M
    reach = np.sqrt(bones.foot**2 - drop**2)  # the foot is flat: the Foot–Toe bone keeps its length
    foot_dir = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], -1)
    toe = ankle + reach * foot_dir - drop * UP
    return Feet(ankle, toe, yaw, planted)


@dataclass(frozen=True)
class PoseInputs:
    hip_xy: np.ndarray  # (T, 2)
    heading: np.ndarray  # (T,) radians
    lean: np.ndarray  # (T,) radians, torso pitched forward
    crouch: np.ndarray  # (T,) metres the hips drop below standing
    palm_target: np.ndarray  # (T, 2, 3) where the palms should be (left, right)
    reach: np.ndarray  # (T, 2) 0 = arms hang, 1 = palms on their targets
    hip_bob: np.ndarray | None = None  # (T,) metres added to the hips' height (gait sway)


def _spine(hip, fwd, lean, b: BoneLengths):
    def seg(start, frac, length):
        a = (lean * frac)[:, None]
        return start + length * (np.cos(a) * UP + np.sin(a) * fwd)

    ab = seg(hip, 0.3, b.hip_ab)
    chest = seg(ab, 0.8, b.ab_chest)
    neck = seg(chest, 1.0, b.chest_neck)
    head = seg(neck, 0.7, b.neck_head)
    return ab, chest, neck, head


def shoulder_joints(hip, fwd, left, lean, b: BoneLengths):
    """Shoulder (clavicle start) and UArm (shoulder joint), each (T, 2, 3) left, right."""
    _, _, neck, _ = _spine(hip, fwd, lean, b)
    a = lean[:, None]
    trunk = np.cos(a) * UP + np.sin(a) * fwd
    sides = np.stack([left, -left], axis=1)  # (T, 2, 3)
    girdle = (neck - b.neck_shoulder_drop * trunk)[:, None, :]
    shoulder = girdle + 0.5 * b.shoulder_width * sides
    return shoulder, shoulder + b.clavicle * sides


def standing_hip_height(b: BoneLengths) -> float:
    """Hip joint height with the knees a little soft (legs at 96 % of their length)."""
    return b.ankle_height + 0.96 * (b.thigh + b.shank) + b.pelvis_drop


def pose(
    inputs: PoseInputs,
    feet: Feet,
    b: BoneLengths,
    *,
    fps: float,
    swing_phase: np.ndarray | None = None,
) -> np.ndarray:
    """The 21-joint skeleton (T, 21, 3)."""
    T = len(inputs.hip_xy)
    fwd, left = heading_axes(inputs.heading)
    sides = np.stack([left, -left], axis=1)

    # Hips: as high as wanted, but never so high that a leg would have to stretch. A knee
    # near full extension moves fast for small changes, so the legs keep a margin, and the
    # hips' height is smoothed before the reach is enforced once more.
    highest = np.full(T, np.inf)
    for foot in range(2):
        thigh_xy = inputs.hip_xy + sides[:, foot, :2] * b.pelvis_half_width
        horiz = np.linalg.norm(thigh_xy - feet.ankle[:, foot, :2], axis=1)
        max_leg = 0.975 * (b.thigh + b.shank)
        vertical = np.sqrt(np.maximum(max_leg**2 - horiz**2, 0.0))
        highest = np.minimum(highest, feet.ankle[:, foot, 2] + vertical + b.pelvis_drop)
    wanted = standing_hip_height(b) - inputs.crouch
    if inputs.hip_bob is not None:
        wanted = wanted + inputs.hip_bob
    hip_z = np.minimum(wanted, highest)
    hip_z = np.minimum(smooth(hip_z - 0.01, 0.06 * fps), highest)
    # Should the feet fall behind, the hips do not sink to the floor to reach them.
    hip_z = np.maximum(hip_z, standing_hip_height(b) - inputs.crouch - 0.2)
    hip = np.concatenate([inputs.hip_xy, hip_z[:, None]], axis=1)

    ab, chest, neck, head = _spine(hip, fwd, inputs.lean, b)
    shoulder, uarm = shoulder_joints(hip, fwd, left, inputs.lean, b)

    # Arms: the forearm and palm form one segment from the elbow to the palm target.
    arm = b.upper_arm + b.forearm + b.palm
    hang = uarm - 0.93 * arm * UP + (0.06 * fwd)[:, None, :] + 0.03 * sides
    if swing_phase is not None:
        hang = hang + (0.12 * np.sin(swing_phase))[:, None, None] * np.stack([fwd, -fwd], axis=1)
    w = minimum_jerk(inputs.reach)[..., None]
    target = (1 - w) * hang + w * inputs.palm_target
    # A target out of reach would straighten the arm, and a straight arm snaps into a bend
    # when the target comes back. Keep the elbow a little bent instead.
    to_target = target - uarm
    dist = np.linalg.norm(to_target, axis=-1, keepdims=True)
    limit = 0.97 * arm
    target = np.where(dist > limit, uarm + to_target * (limit / np.maximum(dist, 1e-9)), target)
    pole = -UP + 0.6 * sides - 0.4 * fwd[:, None, :]
    elbow, palm = two_bone_ik(uarm, target, b.upper_arm, b.forearm + b.palm, pole)
    wrist = elbow + (palm - elbow) * (b.forearm / (b.forearm + b.palm))

    # Legs: hip joints below and beside the Hip joint; knees bend forward over the feet.
    thigh = hip[:, None, :] + b.pelvis_half_width * sides - b.pelvis_drop * UP
    foot_fwd = np.stack([np.cos(feet.yaw), np.sin(feet.yaw), np.zeros_like(feet.yaw)], -1)
    knee, ankle = two_bone_ik(thigh, feet.ankle, b.thigh, b.shank, foot_fwd + 0.1 * sides)
    # Where a leg could not reach, the toe follows the ankle that was reached.
    toe = feet.toe + (ankle - feet.ankle)

    skel = np.empty((T, NUM_JOINTS, 3))
    skel[:, JOINT["Hip"]], skel[:, JOINT["Ab"]] = hip, ab
    skel[:, JOINT["Chest"]], skel[:, JOINT["Neck"]], skel[:, JOINT["Head"]] = chest, neck, head
    for i, side in enumerate("LR"):
        skel[:, JOINT[f"{side}Shoulder"]] = shoulder[:, i]
        skel[:, JOINT[f"{side}UArm"]] = uarm[:, i]
        skel[:, JOINT[f"{side}FArm"]] = elbow[:, i]
        skel[:, JOINT[f"{side}Hand"]] = wrist[:, i]
        skel[:, JOINT[f"{side}Thigh"]] = thigh[:, i]
        skel[:, JOINT[f"{side}Shin"]] = knee[:, i]
        skel[:, JOINT[f"{side}Foot"]] = ankle[:, i]
        skel[:, JOINT[f"{side}Toe"]] = toe[:, i]
    return skel


def palm_positions(skeleton: np.ndarray, palm_m: float) -> np.ndarray:
    """Palms (…, 2, 3): the wrist plus `palm_m` along the forearm (FArm → Hand)."""
    elbow = skeleton[..., [JOINT["LFArm"], JOINT["RFArm"]], :]
    wrist = skeleton[..., [JOINT["LHand"], JOINT["RHand"]], :]
    d = wrist - elbow
    return wrist + palm_m * d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)


def choose_lean_crouch(
    hip_xy: np.ndarray, heading: np.ndarray, palm_target: np.ndarray, b: BoneLengths
) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the least lean and crouch (T,), (T,) that put both palm targets within easy
    reach of the shoulders (55–88 % of the arm's length)."""
    leans = np.radians(np.arange(0, 71, 5.0))
    crouches = np.arange(0.0, 0.56, 0.05)
    arm = b.upper_arm + b.forearm + b.palm
    T = len(hip_xy)
    fwd, left = heading_axes(heading)
    best_cost = np.full(T, np.inf)
    best = np.zeros((T, 2))
    for lean in leans:
        for crouch in crouches:
            hip = np.concatenate([hip_xy, np.full((T, 1), standing_hip_height(b) - crouch)], axis=1)
            _, uarm = shoulder_joints(hip, fwd, left, np.full(T, lean), b)
            r = np.linalg.norm(palm_target - uarm, axis=-1) / arm  # (T, 2)
            cost = (10 * np.maximum(r - 0.9, 0) + 2 * np.maximum(0.6 - r, 0)).sum(1)
            # People bend at the hips before they bend their knees (the released take leans
            # ~45° over a 0.6 m table with straight legs).
            cost += 0.015 * np.degrees(lean) / 5 + 0.08 * crouch / 0.05
            better = cost < best_cost
            best_cost[better] = cost[better]
            best[better] = (lean, crouch)
    return best[:, 0], best[:, 1]
