"""The action classes of the paper's Table I, and what each intends for the object.

An intent is a few keyframes of the object's pose relative to where it started, in its local
frame at the start (x forward, away from the person, who stands at its back; y to the
person's left; z up): a translation, and a rotation about a pivot. Between keyframes the
intended pose follows a minimum-jerk profile. The object does not obey the intent: hands push
toward it with bounded forces, and physics decides what the object does. An intent may
instead cruise (`Intent.cruise` > 0): a smooth start over that fraction of a segment, a steady
speed, and a smooth stop, as in a long steady push.

Shape: translation (3,) metres, rotation vector (3,) radians, pivot (3,) metres (local frame).
"""

from dataclasses import dataclass
from enum import StrEnum
from itertools import pairwise

import numpy as np

from capture.objects import Category, ConceptualModel


class Action(StrEnum):
    PUSH_FORWARD = "push_forward"
    PULL_BACKWARD = "pull_backward"
    MOVE_LEFT = "move_left"
    MOVE_RIGHT = "move_right"
    TILT_LEFT = "tilt_left"
    TILT_RIGHT = "tilt_right"
    TILT_FRONT = "tilt_front"
    TILT_BACK = "tilt_back"
    ROTATE_CLOCKWISE = "rotate_clockwise"
    ROTATE_ANTICLOCKWISE = "rotate_anticlockwise"
    LIFT_CARRY_FORWARD = "lift_carry_forward"
    LIFT_PLACE_LEFT = "lift_place_left"
    LIFT_PLACE_RIGHT = "lift_place_right"
    LIFT_ROTATE_UP = "lift_rotate_up"
    LIFT_ROTATE_DOWN = "lift_rotate_down"


# Table I: the classes and their numbers of takes (508 in all).
ACTION_CLASSES: dict[str, tuple[tuple[Action, ...], int]] = {
    "translation": (
        (Action.PUSH_FORWARD, Action.PULL_BACKWARD, Action.MOVE_LEFT, Action.MOVE_RIGHT),
        154,
    ),
    "tilt": ((Action.TILT_LEFT, Action.TILT_RIGHT, Action.TILT_FRONT, Action.TILT_BACK), 90),
    "rotate": ((Action.ROTATE_CLOCKWISE, Action.ROTATE_ANTICLOCKWISE), 90),
    "lift_carry": ((Action.LIFT_CARRY_FORWARD,), 71),
    "lift_place": ((Action.LIFT_PLACE_LEFT, Action.LIFT_PLACE_RIGHT), 60),
    "lift_rotate": ((Action.LIFT_ROTATE_UP, Action.LIFT_ROTATE_DOWN), 43),
}
LIFTS = frozenset(
    ACTION_CLASSES["lift_carry"][0]
    + ACTION_CLASSES["lift_place"][0]
    + ACTION_CLASSES["lift_rotate"][0]
)


def largest_remainder(total: int, weights: list[float]) -> list[int]:
    exact = [total * w / sum(weights) for w in weights]
    counts = [int(np.floor(x)) for x in exact]
    for i in sorted(range(len(exact)), key=lambda i: counts[i] - exact[i])[: total - sum(counts)]:
        counts[i] += 1
    return counts


def action_counts(n_takes: int) -> dict[Action, int]:
    """Takes per action for a dataset of n_takes: Table I's class totals (exact at 508), each
    class shared evenly among its actions."""
    classes = list(ACTION_CLASSES.values())
    per_class = largest_remainder(n_takes, [n for _, n in classes])
    counts: dict[Action, int] = {}
    for (actions, _), n in zip(classes, per_class, strict=True):
        counts.update(zip(actions, largest_remainder(n, [1.0] * len(actions)), strict=True))
    return counts


@dataclass(frozen=True)
class Keyframe:
    s: float  # phase of the manipulation, 0 … 1
    translation: tuple[float, float, float]
    rotvec: tuple[float, float, float]


@dataclass(frozen=True)
class Intent:
    keyframes: tuple[Keyframe, ...]
    pivot: tuple[float, float, float]  # the point the rotation turns about, local frame
    support: float  # share of the object's weight the hands carry by intent (1 when lifting)
    cruise: float = 0.0  # 0: minimum jerk; else the ramp at each end of a segment, as a fraction

    def __post_init__(self) -> None:
        s = [k.s for k in self.keyframes]
        if s[0] != 0.0 or s[-1] != 1.0 or any(b <= a for a, b in pairwise(s)):
            raise ValueError(f"Intent keyframes must run from s = 0 to 1, increasing; got {s!r}")
        if not 0.0 <= self.cruise < 0.5:
            raise ValueError(f"Intent.cruise must be in [0, 0.5), got {self.cruise!r}")


def _minimum_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u * u)


def _cruise(u: np.ndarray, r: float) -> np.ndarray:
    """Progress 0 → 1 whose speed rises as a half cosine over [0, r], holds, and falls over
    [1 − r, 1]: the integral of that speed, normalised."""
    u = np.clip(u, 0.0, 1.0)

    def ramp(x):  # area under the rising half cosine from 0 to x (x ≤ r)
        return (x - r / np.pi * np.sin(np.pi * x / r)) / 2

    p = np.where(u < r, ramp(u), np.where(u <= 1 - r, r / 2 + (u - r), 1 - r - ramp(1 - u)))
    return p / (1 - r)


def intended_offset(intent: Intent, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation (..., 3) and rotation vector (..., 3) intended at phases s (...)."""
    s = np.asarray(s, dtype=np.float64)
    ks = np.array([k.s for k in intent.keyframes])
    tr = np.array([k.translation for k in intent.keyframes], dtype=np.float64)
    rv = np.array([k.rotvec for k in intent.keyframes], dtype=np.float64)
    i = np.clip(np.searchsorted(ks, s, side="right") - 1, 0, len(ks) - 2)
    phase = (s - ks[i]) / (ks[i + 1] - ks[i])
    u = (_cruise(phase, intent.cruise) if intent.cruise else _minimum_jerk(phase))[..., None]
    # Keyframe rotations here share one axis per intent, so interpolating the vector is exact.
    return tr[i] + u * (tr[i + 1] - tr[i]), rv[i] + u * (rv[i + 1] - rv[i])


def _k(s, t=(0.0, 0.0, 0.0), r=(0.0, 0.0, 0.0)) -> Keyframe:
    return Keyframe(float(s), tuple(float(v) for v in t), tuple(float(v) for v in r))


# Pushed on its feet, a tripod tips over its front leg long before it slides; people half-lift
# it instead. Other objects are pushed, tilted and turned on the floor.
FLOOR_SUPPORT = {Category.TRIPOD: 0.7}


def make_intent(
    action: Action,
    model: ConceptualModel,
    rng: np.random.Generator,
    cruise_fraction: float = 0.0,
    translation_scale: float = 1.0,
) -> Intent:
    """One draw of what a person doing `action` means the object to do. With `cruise_fraction`
    > 0, that share of pushes, pulls and moves cruise (the draw for it is made only then, so
    that the default datasets do not change); `translation_scale` stretches their distances."""
    kp = model.keypoints
    lo, hi = kp.min(0), kp.max(0)
    floor_z = lo[2]
    centre = (0.0, 0.0, 0.0)
    u = rng.uniform
    if action in (Action.PUSH_FORWARD, Action.PULL_BACKWARD, Action.MOVE_LEFT, Action.MOVE_RIGHT):
        d = u(0.4, 0.9) if action in (Action.PUSH_FORWARD, Action.PULL_BACKWARD) else u(0.3, 0.6)
        d *= translation_scale
        direction = {
            Action.PUSH_FORWARD: (d, 0, 0),
            Action.PULL_BACKWARD: (-d, 0, 0),
            Action.MOVE_LEFT: (0, d, 0),
            Action.MOVE_RIGHT: (0, -d, 0),
        }[action]
        cruise = 0.0
        if cruise_fraction > 0 and u() < cruise_fraction:
            cruise = u(0.15, 0.3)
        return Intent(
            (_k(0), _k(1, direction)),
            centre,
            support=FLOOR_SUPPORT.get(model.category, 0.0),
            cruise=cruise,
        )
    if action in (Action.TILT_LEFT, Action.TILT_RIGHT, Action.TILT_FRONT, Action.TILT_BACK):
        a = np.radians(u(15, 30))
        # Tilting pivots on the bottom edge on the side the top goes to.
        rot, pivot = {
            Action.TILT_FRONT: ((0, a, 0), (hi[0], 0, floor_z)),
            Action.TILT_BACK: ((0, -a, 0), (lo[0], 0, floor_z)),
            Action.TILT_LEFT: ((-a, 0, 0), (0, hi[1], floor_z)),
            Action.TILT_RIGHT: ((a, 0, 0), (0, lo[1], floor_z)),
        }[action]
        hold = u(0.45, 0.6)
        return Intent(
            (_k(0), _k(0.4, r=rot), _k(hold, r=rot), _k(1)),
            pivot,
            support=FLOOR_SUPPORT.get(model.category, 0.0),
        )
    if action in (Action.ROTATE_CLOCKWISE, Action.ROTATE_ANTICLOCKWISE):
        a = np.radians(u(40, 80)) * (-1 if action is Action.ROTATE_CLOCKWISE else 1)
        return Intent(
            (_k(0), _k(1, r=(0, 0, a))), centre, support=FLOOR_SUPPORT.get(model.category, 0.0)
        )
    h = u(0.15, 0.35)
    if action is Action.LIFT_CARRY_FORWARD:
        d = u(0.4, 0.8)
        frames = (_k(0), _k(0.25, (0, 0, h)), _k(0.75, (d, 0, h)), _k(1, (d, 0, 0)))
        return Intent(frames, centre, support=1.0)
    if action in (Action.LIFT_PLACE_LEFT, Action.LIFT_PLACE_RIGHT):
        d = u(0.3, 0.6) * (1 if action is Action.LIFT_PLACE_LEFT else -1)
        frames = (_k(0), _k(0.25, (0, 0, h)), _k(0.7, (0, d, h)), _k(1, (0, d, 0)))
        return Intent(frames, centre, support=1.0)
    a = np.radians(u(15, 30)) * (-1 if action is Action.LIFT_ROTATE_UP else 1)  # up: front rises
    frames = (_k(0), _k(0.25, (0, 0, h)), _k(0.55, (0, 0, h), (0, a, 0)), _k(0.8, (0, 0, h)), _k(1))
    return Intent(frames, centre, support=1.0)
