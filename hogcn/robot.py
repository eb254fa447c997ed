"""`hogcn robot-demo`: human-robot collaboration as in the paper's §VI, in pybullet.

A Franka Panda (pybullet_data; the paper's UR5 is not shipped there) holds the far side of a box
that a replayed person pushes, lifts or rotates. Sensing plus control take `delay` (100 ms): a
command computed from the capture at time t is where the hand is driven at t + delay.

- predictive: at t, HO-GCN predicts the box's next second; the arm is sent to where the
  prediction puts the grasp point at t + delay.
- reactive: the arm is sent to where the grasp point was observed at t, reaching it at t + delay.

Both arms track by inverse kinematics and position-controlled joints with the Panda's force
limits, stepped at 240 Hz. Reported per action: the mean distance between the hand and the grasp
point's real position, over the windows where the box moves; and a frame strip (PNG).
"""

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DELAY_S = 0.1  # sensing and control: one 10 Hz sample
SUBSTEPS = 24  # 240 Hz physics per 10 Hz sample
PANDA_EE_LINK = 11
ACTIONS = ("push_forward", "lift_place_left", "rotate_clockwise")


def register(sub) -> None:
    r = sub.add_parser("robot-demo", help="a robot arm holding a box with a replayed person (§VI)")
    r.add_argument("--method", default="hogcn", help="the predicting method (default hogcn)")
    r.add_argument("--actions", nargs="+", default=list(ACTIONS), help="box actions to replay")
    r.add_argument("--delay-ms", type=float, default=DELAY_S * 1e3, help="sensing + control delay")
    r.add_argument(
        "--out", type=Path, default=Path("results/robot"), help="folder for frame strips"
    )
    r.add_argument("--seed", type=int, default=21, help="seed of the replayed takes")
    r.add_argument("--json", action="store_true", help="print one JSON document")
    r.set_defaults(run=robot_demo)


@dataclass
class Track:
    times: np.ndarray  # (S,) seconds of the 10 Hz samples
    grasp: np.ndarray  # (S, 3) the grasp point's real positions
    keypoints: np.ndarray  # (S, 12, 3)
    human: np.ndarray  # (S, 21, 3)
    moving: np.ndarray  # (S,) bool: the box moves between this sample and the next
    base: np.ndarray  # (3,) where the robot stands
    side: np.ndarray  # (3,) horizontal unit vector from the box towards the robot


def _take(action: str, seed: int):
    from capture.synth.actions import Action
    from capture.synth.actors import ACTORS
    from capture.synth.synthesize import TakeSpec, synthesize_take

    return synthesize_take(
        TakeSpec(0, ACTORS[seed % len(ACTORS)], "box7", Action(action)), seed=seed
    )


def track(take) -> Track:
    """The take at 10 Hz and the grasp point, carried with the box (Kabsch on the keypoints): the
    middle of the top edge of the box's side that faces the robot. The robot stands beside the
    box's path (perpendicular to its travel, away from the person), so that the whole path is in
    reach; for a box that mostly turns in place, opposite the person."""
    from capture.geometry import kabsch
    from capture.skeleton import HIP
    from capture.windows import _sample

    times = np.arange(0.0, (take.num_frames - 1) / take.fps, 0.1)
    frames = times * take.fps
    kp = _sample(take.object_keypoints.astype(np.float64), frames)
    human = _sample(take.skeleton.astype(np.float64), frames)
    c0 = kp[0].mean(0)
    away = c0 - human[0, HIP]
    away[2] = 0.0
    away /= np.linalg.norm(away)
    travel = kp[-1].mean(0) - c0
    travel[2] = 0.0
    if np.linalg.norm(travel) > 0.2:
        side = np.cross([0.0, 0.0, 1.0], travel / np.linalg.norm(travel))
        side = side if side @ away >= 0 else -side
    else:
        side = away
    offsets = kp[0] - c0
    g0 = c0 + side * np.max(offsets @ side) + np.array([0.0, 0.0, offsets[:, 2].max()])
    R, t = kabsch(np.broadcast_to(kp[0], kp.shape), kp)  # frame 0 → each sample
    grasp = np.einsum("sij,j->si", R, g0) + t
    step = np.linalg.norm(np.diff(kp, axis=0), axis=-1).max(-1)  # the fastest keypoint
    moving = np.concatenate([step > 0.002, [False]])
    base = c0 + travel / 2 + side * (np.max(offsets @ side) + 0.45)
    base[2] = 0.0
    return Track(times, grasp, kp, human, moving, base, side)


def targets(tr: Track, method: str, delay_steps: int) -> dict[str, np.ndarray]:
    """Hand targets (S, 3) for each arm: the sample s target is where the hand is driven during
    the step from s to s + 1 (reached at s + 1)."""
    from capture.geometry import apply_delta
    from model import Predictor

    S = len(tr.times)
    reactive = np.full((S, 3), np.nan)
    predictive = np.full((S, 3), np.nan)
    # Observed at s - delay → the reactive hand's target at s.
    for s in range(S):
        reactive[s] = tr.grasp[max(0, s - delay_steps)]
    p = Predictor.load(method)
    ks = np.arange(9, S)  # samples with a full observed second behind them
    pred = p.predict(np.stack([tr.human[k - 9 : k + 1] for k in ks]),
                     np.stack([tr.keypoints[k - 9 : k + 1] for k in ks]), ["box7"] * len(ks))  # fmt: skip
    predictive[:] = reactive  # before a second has been observed, react
    for j, k in enumerate(ks):
        s = k + delay_steps  # the prediction made at k commands the hand at k + delay
        if s >= S:
            break
        # The grasp point moved as the keypoints: Δ at horizon `delay` applied to it.
        g = apply_delta(tr.grasp[k][None], pred.delta[j, delay_steps - 1])[0]
        predictive[s] = g
    return {"predictive": predictive, "reactive": reactive}


def simulate(tr: Track, target: np.ndarray, render_at: list[int] | None = None):
    """The Panda following `target`; returns the hand's positions (S, 3) and rendered frames."""
    import pybullet
    import pybullet_data

    from capture.physics import physics_client

    frames = {}
    with physics_client() as cid:
        pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        pybullet.setTimeStep(1 / 240, physicsClientId=cid)
        pybullet.setGravity(0, 0, -9.81, physicsClientId=cid)
        pybullet.loadURDF("plane.urdf", physicsClientId=cid)
        base, away = tr.base, tr.side
        yaw = np.arctan2(-away[1], -away[0])  # facing the box
        robot = pybullet.loadURDF("franka_panda/panda.urdf", base.tolist(),
                                  pybullet.getQuaternionFromEuler([0, 0, yaw]), useFixedBase=True,
                                  physicsClientId=cid)  # fmt: skip
        joints = [j for j in range(pybullet.getNumJoints(robot, physicsClientId=cid))
                  if pybullet.getJointInfo(robot, j, physicsClientId=cid)[2] == pybullet.JOINT_REVOLUTE]  # fmt: skip
        # A top grasp: the hand points down.
        down = pybullet.getQuaternionFromEuler([np.pi, 0.0, yaw])
        rest = [0, -0.4, 0, -2.2, 0, 1.9, 0.8]
        for j, q in zip(joints, rest, strict=False):
            pybullet.resetJointState(robot, j, q, physicsClientId=cid)
        box = _box_body(pybullet, cid, tr)
        limits = [pybullet.getJointInfo(robot, j, physicsClientId=cid)[10] for j in joints]
        hand = np.zeros((len(tr.times), 3))
        for s in range(len(tr.times)):
            goal = pybullet.calculateInverseKinematics(robot, PANDA_EE_LINK, target[s].tolist(), down,
                                                       maxNumIterations=60, physicsClientId=cid)  # fmt: skip
            for j, q, f in zip(joints, goal, limits, strict=False):
                pybullet.setJointMotorControl2(robot, j, pybullet.POSITION_CONTROL, q, force=f,
                                               physicsClientId=cid)  # fmt: skip
            nxt = min(s + 1, len(tr.times) - 1)
            for _ in range(SUBSTEPS):
                pybullet.stepSimulation(physicsClientId=cid)
            _place_box(pybullet, cid, box, tr, nxt)
            hand[nxt] = pybullet.getLinkState(robot, PANDA_EE_LINK, physicsClientId=cid)[4]
            if render_at and nxt in render_at:
                frames[nxt] = _render(pybullet, cid, tr.grasp[0], away)
        hand[0] = hand[1]
    return hand, frames


def _box_body(pybullet, cid, tr):
    from capture.objects import instance_model

    d = instance_model("box7").dims
    shape = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=[d.depth / 2, d.width / 2, d.height / 2],
                                       rgbaColor=[0.1, 0.7, 0.25, 1], physicsClientId=cid)  # fmt: skip
    body = pybullet.createMultiBody(0, -1, shape, physicsClientId=cid)
    _place_box(pybullet, cid, body, tr, 0)
    return body


def _place_box(pybullet, cid, body, tr, s):
    from capture.geometry import kabsch

    R, _ = kabsch(tr.keypoints[0], tr.keypoints[s])
    c = tr.keypoints[s].mean(0)
    q = _quaternion(R)
    pybullet.resetBasePositionAndOrientation(body, c.tolist(), q, physicsClientId=cid)


def _quaternion(R: np.ndarray) -> list[float]:
    from capture.geometry import matrix_to_axis_angle

    v = matrix_to_axis_angle(R)
    angle = float(np.linalg.norm(v))
    axis = v / angle if angle > 1e-9 else np.array([1.0, 0.0, 0.0])
    return [*(axis * np.sin(angle / 2)).tolist(), float(np.cos(angle / 2))]


def _render(pybullet, cid, at, away, size=(320, 240)):
    eye = at - away * 1.6 + np.array([0.0, 0.0, 1.2]) + np.cross(away, [0, 0, 1]) * 1.2
    view = pybullet.computeViewMatrix(eye.tolist(), (at + away * 0.3).tolist(), [0, 0, 1])
    proj = pybullet.computeProjectionMatrixFOV(55, size[0] / size[1], 0.05, 10)
    _, _, rgb, _, _ = pybullet.getCameraImage(size[0], size[1], view, proj,
                                             renderer=pybullet.ER_TINY_RENDERER, physicsClientId=cid)  # fmt: skip
    return np.asarray(rgb, dtype=np.uint8).reshape(size[1], size[0], 4)[..., :3]


def run_action(action: str, method: str, delay_s: float, seed: int, out: Path) -> dict:
    take = _take(action, seed)
    tr = track(take)
    delay_steps = max(1, round(delay_s / 0.1))
    tg = targets(tr, method, delay_steps)
    moving = np.flatnonzero(tr.moving)
    strip_at = (
        [int(i) for i in np.linspace(moving[0], moving[-1], 5).round()] if len(moving) else [1]
    )
    result, strips = {"action": action}, {}
    for arm in ("predictive", "reactive"):
        hand, frames = simulate(tr, tg[arm], render_at=strip_at)
        err = np.linalg.norm(hand - tr.grasp, axis=-1)
        judged = np.flatnonzero(tr.moving[:-1]) + 1  # samples reached while the box moves
        judged = judged[judged >= 10]  # after the first observed second
        result[f"{arm}_error_m"] = round(float(err[judged].mean()), 4) if len(judged) else None
        result[f"{arm}_target_error_m"] = (
            round(float(np.linalg.norm(tg[arm] - tr.grasp, axis=-1)[judged].mean()), 4)
            if len(judged)
            else None
        )
        strips[arm] = [frames[i] for i in strip_at if i in frames]
    result["samples"] = len(judged)
    result["strip"] = str(_save_strip(strips, tr.times[strip_at], out / f"{action}.png", action))
    return result


def _save_strip(strips: dict, times: np.ndarray, path: Path, action: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [k for k in strips if strips[k]]
    cols = max(len(strips[k]) for k in rows)
    fig, axes = plt.subplots(len(rows), cols, figsize=(2.4 * cols, 2.0 * len(rows)), squeeze=False)
    for r, arm in enumerate(rows):
        for c in range(cols):
            ax = axes[r][c]
            ax.axis("off")
            if c < len(strips[arm]):
                ax.imshow(strips[arm][c])
                ax.set_title(f"{arm} · {times[c]:.1f} s", fontsize=7)
    fig.suptitle(f"box7, {action}: the Panda holding the side facing it", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def robot_demo(args: argparse.Namespace) -> int:
    from hogcn.cli import emit

    rows = [
        run_action(a, args.method, args.delay_ms / 1e3, args.seed, args.out) for a in args.actions
    ]
    doc = {"method": args.method, "delay_ms": args.delay_ms, "actions": rows}
    lines = [f"{args.method}, delay {args.delay_ms:.0f} ms: mean hand-to-grasp-point distance while the box moves",
             f"{'action':<20} {'predictive (m)':>15} {'reactive (m)':>13} {'samples':>8}  strip"]  # fmt: skip
    for r in rows:
        lines.append(f"{r['action']:<20} {r['predictive_error_m']!s:>15} {r['reactive_error_m']!s:>13} "
                     f"{r['samples']:>8}  {r['strip']}")  # fmt: skip
    emit(doc, as_json=args.json, text="\n".join(lines))
    return 0
