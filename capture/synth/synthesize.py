"""One synthetic take from a seed, and a dataset of many.

A take runs idle → approach → reach → manipulate → release → rest. The person walks up to the
object's back, reaches its grasp points (leaning and crouching as needed), holds it still for
a moment (windows with c = 0, as in the paper), moves it with bounded hand forces (physics
decides how it moves), lets go and steps back. A walk-in push (`Variation.walk_in_fraction`)
runs idle → approach → push instead: the person reaches out while walking and pushes without
stopping, as in the paper's released take. Every take depends only on (seed, index), so a
dataset is the same whatever the number of worker processes.
"""

import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from capture.geometry import matrix_to_quaternion
from capture.objects import CATALOGUE, Category, ConceptualModel, instance_model
from capture.synth import body
from capture.synth.actions import (
    ACTION_CLASSES,
    LIFTS,
    Action,
    action_counts,
    intended_offset,
    largest_remainder,
    make_intent,
)
from capture.synth.actors import ACTORS, Actor
from capture.synth.gait import deepmimic_walk
from capture.synth.manipulate import ManipulationPlan, simulate
from capture.take import Take, TakeMeta, save, write_manifest

FPS = 120.0
SOURCE = "synthetic"


@dataclass(frozen=True)
class Variation:
    """Departures from the default dataset, each off by default and drawn only when on (so that
    the default takes do not change): `cruise_fraction` of pushes, pulls and moves cruise at a
    steady speed (`capture.synth.actions.Intent.cruise`), `translation_scale` stretches their
    distances, `gait_sway` scales the pelvis's bob, sway and surge and the trunk's pitch over
    each step (1: amplitudes as in the paper's released take; README, "The synthesizer"), and
    `swing_scale` lengthens each foot's swing (the walk clip's 0.5 s by default; the released
    take's person, pushing a table, swings for about 0.66 s), and `walk_in_fraction` of the
    forward pushes are walked into: the person arrives walking, reaches out on the way and
    pushes at once, and the push cruises (the released take: walking up at 0.45–0.57 m/s, the
    hips still at 0.4 m/s as the table starts, which then moves at a steady 0.4 m/s), and
    `duration_scale` stretches the time pushes, pulls and moves take (with `translation_scale`
    at the same value: the same speeds, for longer; the released take's table moves at a
    steady 0.4 m/s for over a second, where a default synthetic table moving so is about to
    stop: `hogcn probe --kinematics`)."""

    cruise_fraction: float = 0.0
    translation_scale: float = 1.0
    gait_sway: float = 0.0
    swing_scale: float = 1.0
    walk_in_fraction: float = 0.0
    duration_scale: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.cruise_fraction <= 1.0:
            raise ValueError(f"cruise_fraction must be in [0, 1], got {self.cruise_fraction!r}")
        if not 0.1 <= self.translation_scale <= 5.0:
            raise ValueError(
                f"translation_scale must be in [0.1, 5], got {self.translation_scale!r}"
            )
        if not 0.0 <= self.gait_sway <= 3.0:
            raise ValueError(f"gait_sway must be in [0, 3], got {self.gait_sway!r}")
        if not 0.5 <= self.swing_scale <= 3.0:
            raise ValueError(f"swing_scale must be in [0.5, 3], got {self.swing_scale!r}")
        if not 0.0 <= self.walk_in_fraction <= 1.0:
            raise ValueError(f"walk_in_fraction must be in [0, 1], got {self.walk_in_fraction!r}")
        if not 0.5 <= self.duration_scale <= 5.0:
            raise ValueError(f"duration_scale must be in [0.5, 5], got {self.duration_scale!r}")

    def manifest(self) -> dict:
        """The fields that differ from the default, for the dataset's manifest."""
        return {k: v for k, v in vars(self).items() if v != getattr(Variation(), k)}


def grasp_points(model: ConceptualModel, action: Action) -> np.ndarray:
    """Left and right palm points (2, 3) in the model's local frame, on the side facing the
    person (who stands at −x, facing +x; their left is +y)."""
    d = model.dims
    W, L, H, h1 = d.width, d.depth, d.height, d.lower
    lift = action in LIFTS
    c = model.category
    if c is Category.CHAIR:
        pts = [(0.0, W / 2, h1 - 0.02)] if lift else [(-L / 2, min(0.16, W / 2 - 0.06), H)]
    elif c is Category.TABLE:
        # Lifted from one edge a table would pivot on its far legs: it is lifted by its sides.
        pts = [(0.0, W / 2, H)] if lift else [(-L / 2, min(0.22, W / 2 - 0.05), H)]
    elif c is Category.BOX:
        pts = [(0.0, W / 2, 0.65 * H)] if lift else [(-L / 2, W / 4, 0.85 * H)]
    elif c is Category.BOARD:
        # By its two edges, one hand higher than the other: a tall panel pushed at one height
        # would tip over its feet.
        return (
            np.array([(0.0, W / 2, h1 + 0.75 * (H - h1)), (0.0, -W / 2, h1 + 0.3 * (H - h1))])
            - model.origin_floor_frame
        )
    elif c is Category.TRIPOD:
        # Like a pole: one hand above the other, so the hands can keep it upright.
        return np.array([(0.0, 0.04, h1 + 0.3), (0.0, -0.04, h1 + 0.05)]) - model.origin_floor_frame
    else:  # basket: by its two handles
        pts = [(0.0, W / 2, H)]
    x, y, z = pts[0]
    floor_frame = np.array([(x, y, z), (x, -y, z)])
    return floor_frame - model.origin_floor_frame


@dataclass(frozen=True)
class TakeSpec:
    index: int
    actor: Actor
    object_id: str
    action: Action


# The paper's unseen-instance set (chairs 3 and 4) is 471 of its 18,343 windows, 2.6 %: those
# two chairs appear in few takes. Here each gets 15 % of another object's share (2.9 %).
UNSEEN_SHARE = 0.15


def dataset_specs(n_takes: int, seed: int) -> list[TakeSpec]:
    """Which actor, object and action each take gets: Table I's proportions of actions; the
    objects spread evenly over every action (chairs 3 and 4 rarer, as in the paper), actors
    in turn."""
    rng = np.random.default_rng([seed, 0x5EED])
    objects = list(CATALOGUE)
    weights = [UNSEEN_SHARE if o in ("chair3", "chair4") else 1.0 for o in objects]
    per_object = dict(zip(objects, largest_remainder(n_takes, weights), strict=True))
    # Deal the objects' takes over the actions: the pool is shuffled once, then cut by action.
    pool = [o for o in objects for _ in range(per_object[o])]
    pool = [pool[i] for i in rng.permutation(len(pool))]
    specs, i = [], 0
    for action, count in action_counts(n_takes).items():
        for k in range(count):
            specs.append(TakeSpec(i, ACTORS[(i + k) % len(ACTORS)], pool[i], action))
            i += 1
    return specs


def _class_of(action: Action) -> str:
    return next(name for name, (acts, _) in ACTION_CLASSES.items() if action in acts)


MANIPULATION_S = {
    "translation": (1.4, 2.4),
    "tilt": (1.8, 2.6),
    "rotate": (1.6, 2.4),
    "lift_carry": (2.2, 3.2),
    "lift_place": (2.0, 3.0),
    "lift_rotate": (2.2, 3.2),
}


def synthesize_take(spec: TakeSpec, seed: int, variation: Variation = Variation()) -> Take:
    rng = np.random.default_rng([seed, spec.index])
    actor, b = spec.actor, spec.actor.bones
    inst = CATALOGUE[spec.object_id]
    model = instance_model(spec.object_id)
    u = rng.uniform
    # Drawn only when asked for, so that the default takes do not change.
    walk_in = (
        spec.action is Action.PUSH_FORWARD
        and variation.walk_in_fraction > 0
        and u() < variation.walk_in_fraction
    )

    # Timeline (seconds). Take lengths follow the paper's 6.3 ± 1.4 s: the idle, manipulation
    # and rest phases stretch or shrink to a drawn total.
    idle = u(0.3, 1.0)
    approach_m = u(0.3, 1.0)
    # Walking pace from the captured walk clip, scaled to the actor's legs, a little slower
    # when walking up to something; the minimum-jerk path peaks at ~1.9× its mean speed.
    leg = b.thigh + b.shank + b.ankle_height
    cycle = deepmimic_walk()
    pace = cycle.stride_for(leg) / cycle.cycle_s * u(0.75, 1.05)
    approach = max(0.7, 1.5 * approach_m / pace)
    reach = u(0.5, 0.8)
    hold_before, hold_after = u(0.1, 0.4), u(0.1, 0.3)
    if walk_in:
        walk_in_path = _walk_in(u)
        approach_m, approach = walk_in_path.distance_m, walk_in_path.duration_s
        hold_before = u(0.0, 0.1)
    manip = u(*MANIPULATION_S[_class_of(spec.action)])
    release, rest = u(0.4, 0.7), u(0.4, 1.1)
    base = idle + approach + reach + hold_before + manip + hold_after + release + rest
    extra = float(np.clip(rng.normal(5.8, 1.7), 3.4, 11.0)) - base
    idle = max(0.2, idle + 0.25 * extra)
    yaw0 = u(-np.pi, np.pi)
    intent = make_intent(
        spec.action,
        model,
        rng,
        1.0 if walk_in else variation.cruise_fraction,
        variation.translation_scale,
    )
    grasp_local = grasp_points(model, spec.action)
    path_m, peak_z = _intended_stance_path(intent, model, grasp_local)
    # The person walks the object's way; at no more than their walking pace.
    stretch = variation.duration_scale if _class_of(spec.action) == "translation" else 1.0
    manip = max(1.2, stretch * (manip + 0.45 * extra), 2.2 * path_m / pace)
    # Room after the planned release for the hands to hold on while the object steadies.
    rest = max(0.3 + ManipulationPlan.max_hold_extra_s, rest + 0.3 * extra)
    t_arrive = idle + approach
    # Walking in, the hands reach out on the way and touch a moment before the hips arrive, so
    # that the object is under way as they do.
    t_contact = t_arrive - walk_in_path.early_contact_s if walk_in else t_arrive + reach
    t_m0 = t_contact + hold_before
    t_m1 = t_m0 + manip
    t_release = t_m1 + hold_after
    duration = t_release + release + rest

    plan = ManipulationPlan(
        model=model,
        friction=inst.friction,
        yaw0=yaw0,
        intent=intent,
        grasp_local=grasp_local,
        contact_s=(t_contact, t_release),
        manipulate_s=(t_m0, t_m1),
        duration_s=duration,
    )
    track = simulate(plan, FPS)
    t_release = track.release_s
    T = len(track.origin)
    t = np.arange(T) / FPS

    # Where the person stands: behind the grasp points, facing the object's +x.
    x_axis = track.R[:, :, 0]
    heading_obj = np.unwrap(np.arctan2(x_axis[:, 1], x_axis[:, 0]))
    fwd, left = body.heading_axes(heading_obj)
    grasp_mid = track.grasp.mean(1)
    behind = grasp_local.mean(0)[0] - model.keypoints[:, 0].min()  # object depth behind the hands
    # Further back for a push at table height, closer for what must be held high.
    upright = (
        0.40 + 0.15 * np.clip(grasp_mid[0, 2], 0.0, 1.0) - 0.5 * np.clip(peak_z - 1.2, 0.0, 0.6)
    )
    standoff = max(upright, behind + 0.16) + u(-0.03, 0.05)
    stance = grasp_mid[:, :2] - standoff * fwd[:, :2]
    start = stance[0] - approach_m * fwd[0, :2] + u(-0.25, 0.25) * left[0, :2]

    if walk_in:
        hip_xy = walk_in_path.hips(t - idle, start, stance)
    else:
        hip_xy = stance.copy()
        walk = body.minimum_jerk((t - idle) / approach)[:, None]
        before = t < t_arrive
        hip_xy[before] = (start + walk * (stance[0] - start))[before]
    # Step back once the hands are mostly off the object.
    back = (
        u(0.15, 0.3) * body.minimum_jerk((t - t_release - 0.5 * release) / (release + 0.3))[:, None]
    )
    after = t >= t_release
    i_rel = min(T - 1, round(t_release * FPS))
    hip_xy[after] = (stance[i_rel] - back * fwd[i_rel, :2])[after]
    hip_xy = body.smooth(hip_xy, 0.05 * FPS)
    heading = body.smooth(heading_obj + u(-0.08, 0.08), 0.08 * FPS)

    # Arms: reach out just before arriving, hold while in contact, come back on release.
    reach_start = t_contact - reach - 0.1 if walk_in else t_arrive - 0.1
    reach_w = np.clip((t - reach_start) / (reach + 0.1), 0, 1)
    reach_w = np.where(t < t_release, reach_w, np.clip(1 - (t - t_release) / release, 0, 1))
    reach_w = np.stack([reach_w, reach_w], axis=1)
    lean, crouch = body.choose_lean_crouch(hip_xy, heading, track.grasp, b)
    ramp = body.minimum_jerk(reach_w[:, 0])
    lean = body.smooth(body.running_max(lean * ramp, round(0.15 * FPS)), 0.1 * FPS)
    crouch = body.smooth(body.running_max(crouch * ramp, round(0.15 * FPS)), 0.1 * FPS)

    gait = body.Gait(
        step_s=variation.swing_scale * cycle.swing_s, max_step_m=1.1 * cycle.stride_for(leg)
    )
    feet = body.plan_feet(hip_xy, heading, b, FPS, gait)
    travelled = np.cumsum(np.r_[0.0, np.linalg.norm(np.diff(hip_xy, axis=0), axis=1)])
    swing = 2 * np.pi * travelled / cycle.stride_for(leg)  # the arms swing once per stride
    hip_bob = None
    if variation.gait_sway:
        hip_xy, lean, hip_bob = _sway(hip_xy, heading, lean, feet, b, gait, variation.gait_sway, u)
    inputs = body.PoseInputs(hip_xy, heading, lean, crouch, track.grasp, reach_w, hip_bob)
    skeleton = body.pose(inputs, feet, b, fps=FPS, swing_phase=swing)

    pose = np.concatenate([track.origin, matrix_to_quaternion(track.R)], axis=1)
    meta = TakeMeta(
        actor=actor.id,
        action=spec.action.value,
        source=SOURCE,
        object=spec.object_id,
        extra={
            "seed": seed,
            "index": spec.index,
            "palm_m": round(b.palm, 5),
            "grasp_local": np.round(grasp_local, 5).tolist(),
            "height_m": actor.height_m,
            "sex": actor.sex,
            "phases_s": {
                "approach": round(idle, 3),
                "reach": round(t_arrive, 3),
                "contact": round(t_contact, 3),
                "manipulate": [round(t_m0, 3), round(t_m1, 3)],
                "release": round(t_release, 3),
                "end": round(duration, 3),
            },
        },
    )
    return Take(
        skeleton=skeleton.astype(np.float32),
        object_keypoints=track.keypoints.astype(np.float32),
        object_pose=pose.astype(np.float32),
        moving=moving_from_keypoints(track.keypoints, FPS),
        valid=np.ones(T, dtype=bool),
        fps=FPS,
        meta=meta,
        contact=track.contact.astype(np.uint8),
    )


@dataclass(frozen=True)
class _WalkIn:
    """The hips of a walk-in push: from rest they speed up over `ramp_s` to a steady walk,
    arrive at the object's back still walking, then hand over to the stance behind the moving
    object over `handover_s`: they keep some way on while it starts (the hips come up to
    the hands), so walking and pushing run together."""

    speed_mps: float
    ramp_s: float
    duration_s: float
    handover_s: float
    early_contact_s: float  # the hands touch the object this long before the hips arrive

    @property
    def distance_m(self) -> float:
        return self.speed_mps * (self.duration_s - self.ramp_s / 2)

    def hips(self, t: np.ndarray, start: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """t (T,) seconds from the start of the approach; start (2,); stance (T, 2) → (T, 2)."""
        along = stance[0] - start  # at distance_m, or a little more when started to one side
        r = self.ramp_s
        walked = np.where(
            t < r,
            np.clip(t, 0, None) / 2 - r / (2 * np.pi) * np.sin(np.pi * np.clip(t, 0, None) / r),
            r / 2 + (t - r),
        )  # the integral of a speed rising as a half cosine, then steady
        walking = start + (walked / (self.duration_s - r / 2))[:, None] * along  # (T, 2)
        handover = 1 - body.minimum_jerk((t - self.duration_s) / self.handover_s)[:, None]
        arrived = (t >= self.duration_s)[:, None]
        # Equal to the walk at arrival in place and speed; the stance once handed over.
        return np.where(arrived, stance + handover * (walking - stance), walking)


def _walk_in(u) -> _WalkIn:
    speed, ramp = u(0.4, 0.65), u(0.3, 0.6)
    distance = u(0.6, 1.2)
    return _WalkIn(speed, ramp, distance / speed + ramp / 2, u(0.4, 0.8), u(0.15, 0.3))


def _sway(hip_xy, heading, lean, feet: body.Feet, b, gait: body.Gait, scale: float, u):
    """The pelvis and trunk over each step, from the planned feet: the pelvis rises over the
    stance leg (highest at mid-swing of the other), shifts towards the stance foot and slows
    at mid-stance; the trunk pitches with it. Amplitudes are drawn per take and scaled by
    `scale`; standing still (no foot in swing) adds nothing. Returns hip_xy, lean, hip_bob."""
    lift = (feet.ankle[..., 2] - b.ankle_height) / gait.lift_m  # (T, 2): 0 planted, 1 mid-swing
    step = lift.sum(1)

    def oscillation(x):  # x less its local mean over about a stride: zero when standing
        return x - body.smooth(x, 0.25 * FPS)

    bob_m, side_m, surge_mps, pitch_rad = (
        scale * u(0.015, 0.03),
        scale * u(0.01, 0.025),
        scale * u(0.05, 0.15),
        scale * np.radians(u(2.0, 5.0)),
    )
    rise = oscillation(step)
    fwd, left = body.heading_axes(heading)
    side = side_m * (lift[:, 1] - lift[:, 0])  # towards the planted foot (left is foot 0)
    surge = -surge_mps * oscillation(np.cumsum(rise) / FPS)  # slowest at the highest point
    hip_xy = hip_xy + side[:, None] * left[:, :2] + surge[:, None] * fwd[:, :2]
    return hip_xy, lean + pitch_rad * rise, bob_m * rise


def _intended_stance_path(
    intent, model: ConceptualModel, grasp_local: np.ndarray
) -> tuple[float, float]:
    """How far the hands' midpoint travels under the intent (m), counting the turn of a
    person standing ~0.5 m behind it, and how high it gets above the floor (m)."""
    from capture.geometry import axis_angle_to_matrix

    s = np.linspace(0.0, 1.0, 60)
    tr, rv = intended_offset(intent, s)
    pivot = np.asarray(intent.pivot)
    mid = grasp_local.mean(0)
    R = axis_angle_to_matrix(rv)
    points = np.einsum("sij,j->si", R, mid - pivot) + pivot + tr
    turn = np.abs(np.diff(rv[:, 2])).sum() * 0.5
    path = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum() + turn)
    return path, float(points[:, 2].max() + model.floor_height)


def moving_from_keypoints(keypoints: np.ndarray, fps: float) -> np.ndarray:
    """1 where the object moves more than 5 mm or 1° over the 0.1 s centred on a frame."""
    from capture.geometry import keypoint_delta
    from capture.windows import moving_label

    h = max(1, round(0.05 * fps))
    idx = np.arange(len(keypoints))
    a, b = np.clip(idx - h, 0, len(idx) - 1), np.clip(idx + h, 0, len(idx) - 1)
    return moving_label(keypoint_delta(keypoints[a], keypoints[b])).astype(np.uint8)


def take_name(spec: TakeSpec) -> str:
    return f"synth_{spec.index:04d}_{spec.actor.id}_{spec.object_id}_{spec.action.value}.npz"


def _write(args: tuple[TakeSpec, int, str, Variation]) -> str:
    spec, seed, out, variation = args
    path = Path(out) / take_name(spec)
    save(synthesize_take(spec, seed, variation), path)
    return path.name


def synthesize_dataset(
    out: str | Path,
    *,
    n_takes: int = 508,
    seed: int = 0,
    workers: int = 1,
    variation: Variation = Variation(),
    progress=None,
) -> Path:
    """Write n_takes takes and a manifest into `out`, with `variation`'s departures from the
    default dataset (none by default)."""
    if n_takes < 1:
        raise ValueError(f"n_takes must be at least 1, got {n_takes!r}")
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("synth_*.npz"):
        old.unlink()
    jobs = [(s, seed, str(out), variation) for s in dataset_specs(n_takes, seed)]
    if workers == 1:
        for _ in map(_write, jobs):
            if progress:
                progress()
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for _ in pool.map(_write, jobs, chunksize=4):
                if progress:
                    progress()
    generator = {"seed": seed, "n_takes": n_takes, "fps": FPS, **variation.manifest()}
    return write_manifest(out, {"generator": generator})


def describe(take: Take) -> str:
    return json.dumps(json.loads(take.meta.to_json()), indent=1)
