"""The synthesizer, held to the realism limits that `hogcn data stats` reports."""

import json
import subprocess
import sys

import numpy as np
import pytest

from capture.objects import CATALOGUE, instance_model
from capture.stats import Limits, dataset_stats, take_stats
from capture.synth.actions import ACTION_CLASSES, Action, Intent, Keyframe, action_counts
from capture.synth.actors import ACTORS
from capture.synth.manipulate import ManipulationPlan, simulate
from capture.synth.synthesize import (
    TakeSpec,
    Variation,
    dataset_specs,
    synthesize_dataset,
    synthesize_take,
    take_name,
)
from capture.take import load, save, write_manifest
from capture.windows import load_windows

OBJECTS = ["chair1", "table2", "box7", "board1", "tripod1", "basket1", "chair3", "box9", "table1", "chair2",
           "box8", "chair4", "tripod1", "basket1", "table2"]  # fmt: skip


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """One take of every action, on a spread of objects and actors."""
    out = tmp_path_factory.mktemp("tiny")
    for i, action in enumerate(Action):
        spec = TakeSpec(i, ACTORS[i % len(ACTORS)], OBJECTS[i], action)
        save(synthesize_take(spec, seed=7), out / take_name(spec))
    write_manifest(out)
    return out


@pytest.fixture(scope="module")
def tiny_takes(tiny):
    return [load(p) for p in sorted(tiny.glob("synth_*.npz"))]


def test_table_one_proportions():
    counts = action_counts(508)
    for actions, n in ACTION_CLASSES.values():
        assert sum(counts[a] for a in actions) == n
    assert sum(action_counts(37).values()) == 37
    specs = dataset_specs(508, seed=0)
    assert {s.object_id for s in specs} == set(CATALOGUE)
    assert {s.actor.id for s in specs} == {a.id for a in ACTORS}
    assert sum(a.sex == "female" for a in ACTORS) == 2 and len(ACTORS) == 6


def test_realism_within_limits(tiny_takes):
    limits = Limits()
    for take in tiny_takes:
        s = take_stats(take)
        name = f"{take.meta.object} {take.meta.action}"
        assert s["rigid_bone_spread_m"] < 0.001, name
        assert s["lowest_joint_m"] > limits.floor_m and s["lowest_keypoint_m"] > limits.floor_m, (
            name
        )
        assert s["palm_to_grasp_max_m"] < limits.palm_to_grasp_m, name
        assert s["foot_skate_max_m"] < limits.foot_skate_m, name
        assert s["joint_speed_p99"] < limits.joint_speed_p99, name
        assert s["joint_speed_max"] < limits.joint_speed_max, name
        assert s["joint_accel_p99"] < limits.joint_accel_p99, name
        assert s["untouched_motion_fraction"] < limits.untouched_motion_fraction, name
        assert 3.5 < s["duration_s"] < 11.0, name
        assert s["planted_stretches"] >= 2, name  # the person stands and steps


def test_wrist_sits_a_hand_away_from_the_keypoints(tiny_takes):
    # In the released take the wrist stays 13–19 cm from the nearest keypoint while pushing.
    w = dataset_stats(tiny_takes)["wrist_to_keypoint_while_moving_mm"]
    assert 80 < w[1] < 220, w


def test_objects_move_only_when_held_and_windows_of_both_kinds_exist(tiny):
    w = load_windows(tiny)
    still = w.at_rest & (w.moving.sum(1) == 0)
    starting = w.at_rest & (w.moving[:, -1] == 1)
    assert still.sum() > 20 and starting.sum() > 5
    for take in (load(p) for p in sorted(tiny.glob("synth_*.npz"))):
        moving = take.moving.astype(bool)
        held = take.contact.any(1)
        # Motion starts only once a hand is on the object.
        first = np.argmax(moving)
        assert held[: first + 1].any(), take.meta.action


def _tracking_error(object_id: str) -> float:
    model = instance_model(object_id)
    intent = Intent(
        (Keyframe(0.0, (0, 0, 0), (0, 0, 0)), Keyframe(1.0, (0.6, 0, 0), (0, 0, 0))), (0, 0, 0), 0.0
    )
    top = model.keypoints[:, 2].max()
    grasp = np.array(
        [(model.keypoints[:, 0].min(), 0.15, top), (model.keypoints[:, 0].min(), -0.15, top)]
    )
    plan = ManipulationPlan(
        model, CATALOGUE[object_id].friction, 0.0, intent, grasp, (0.2, 2.2), (0.3, 1.8), 2.8
    )
    track = simulate(plan)
    t = np.arange(len(track.origin)) / 120.0
    s = np.clip((t - 0.3) / 1.5, 0, 1)
    intended = 0.6 * s**3 * (10 - 15 * s + 6 * s * s)
    return float(np.abs((track.origin[:, 0] - track.origin[0, 0]) - intended).max())


def test_one_intent_moves_light_and_heavy_objects_differently():
    box, desk = _tracking_error("box7"), _tracking_error("table2")
    assert desk > 1.5 * box, (box, desk)


def test_same_dataset_whatever_the_workers(tmp_path):
    a = synthesize_dataset(tmp_path / "a", n_takes=4, seed=3, workers=1).parent
    b = synthesize_dataset(tmp_path / "b", n_takes=4, seed=3, workers=2).parent
    for pa in sorted(a.glob("synth_*.npz")):
        ta, tb = load(pa), load(b / pa.name)
        np.testing.assert_array_equal(ta.skeleton, tb.skeleton)
        np.testing.assert_array_equal(ta.object_keypoints, tb.object_keypoints)
    assert json.loads((a / "manifest.json").read_text()) == json.loads(
        (b / "manifest.json").read_text()
    )


def test_cli_stats_and_windows(tiny):
    run = [sys.executable, "-m", "hogcn", "data"]
    r = subprocess.run(
        [*run, "stats", str(tiny), "--json"], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["dataset"]["takes"] == len(Action) and doc["real"]["takes"] == 1
    r = subprocess.run(
        [*run, "windows", str(tiny), "--json"], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["paper"]["seen"] == 17_872 and doc["counts"]["all"]["seen"] > 0
    text = subprocess.run([*run, "windows", str(tiny), "--split", "window"], capture_output=True, text=True,
                          timeout=120).stdout  # fmt: skip
    assert "12,908" in text and "the paper's" in text


def test_cruising_pushes_hold_a_steadier_speed():
    """`cruise_fraction`: the same push spec, cruising, keeps a steadier object speed (peak over
    mean while moving) than with minimum jerk, and the default (0) draws nothing extra."""
    spec = next(s for s in dataset_specs(40, seed=2) if s.action is Action.PUSH_FORWARD)

    def peak_over_mean(take):
        c = take.object_keypoints.mean(1)
        v = np.linalg.norm(np.diff(c, axis=0), axis=1) * take.fps
        moving = v > 0.05
        return v[moving].max() / v[moving].mean()

    plain = synthesize_take(spec, 2)
    cruising = synthesize_take(spec, 2, Variation(cruise_fraction=1.0))
    assert peak_over_mean(cruising) < 0.9 * peak_over_mean(plain)
    np.testing.assert_array_equal(
        synthesize_take(spec, 2, Variation(cruise_fraction=0.0)).skeleton, plain.skeleton
    )
    with pytest.raises(ValueError, match=r"cruise_fraction must be in \[0, 1\], got 2"):
        Variation(cruise_fraction=2)


def test_translation_scale_stretches_pushes_only():
    from capture.synth.actions import make_intent

    model = instance_model("box8")
    for action, scaled in ((Action.PUSH_FORWARD, True), (Action.TILT_LEFT, False)):
        a = make_intent(action, model, np.random.default_rng(1))
        b = make_intent(action, model, np.random.default_rng(1), translation_scale=2.0)
        ratio = 2.0 if scaled else 1.0
        np.testing.assert_allclose(
            np.array(b.keyframes[-1].translation), ratio * np.array(a.keyframes[-1].translation)
        )
        assert b.keyframes[-1].rotvec == a.keyframes[-1].rotvec


def test_duration_scale_makes_pushes_longer_at_the_same_speed():
    """`duration_scale` with `translation_scale` at the same value: a push goes twice as far in
    twice the time, at about the default's speed; a tilt keeps its timing; the default draws
    nothing extra."""
    specs = dataset_specs(40, seed=2)
    push = next(s for s in specs if s.action is Action.PUSH_FORWARD)
    tilt = next(s for s in specs if s.action is Action.TILT_LEFT)
    longer = Variation(translation_scale=2.0, duration_scale=2.0)

    def manipulation_s(take):
        t0, t1 = take.meta.extra["phases_s"]["manipulate"]
        return t1 - t0

    def travel_and_mean_speed(take):
        c = take.object_keypoints.mean(1)
        v = np.linalg.norm(np.diff(c, axis=0), axis=1) * take.fps
        return np.linalg.norm(c[-1] - c[0]), v[v > 0.05].mean()

    plain, long = synthesize_take(push, 2), synthesize_take(push, 2, longer)
    assert manipulation_s(long) == pytest.approx(2 * manipulation_s(plain), abs=2e-3)
    (d0, v0), (d1, v1) = travel_and_mean_speed(plain), travel_and_mean_speed(long)
    assert d1 == pytest.approx(2 * d0, rel=0.1) and v1 == pytest.approx(v0, rel=0.25)
    assert manipulation_s(synthesize_take(tilt, 2, longer)) == pytest.approx(
        manipulation_s(synthesize_take(tilt, 2)), abs=1e-9
    )
    np.testing.assert_array_equal(
        synthesize_take(push, 2, Variation(duration_scale=1.0)).skeleton, plain.skeleton
    )
    with pytest.raises(ValueError, match=r"duration_scale must be in \[0.5, 5\], got 0.1"):
        Variation(duration_scale=0.1)


def test_gait_sway_moves_the_trunk_over_each_step():
    """`gait_sway`: while the person walks the object along, the trunk, head and hands move
    against the pelvis about as in the paper's released take (head ~0.14 m/s there); without it
    the upper body rides the pelvis rigidly. The object, the rigid bones and the default takes
    are unchanged."""
    spec = next(
        s
        for s in dataset_specs(60, seed=2)
        if s.action is Action.PUSH_FORWARD and s.object_id.startswith("box")
    )
    plain, swaying = synthesize_take(spec, 2), synthesize_take(spec, 2, Variation(gait_sway=1.0))

    def head_against_hip(take):
        c = take.object_keypoints.mean(1)
        moving = np.linalg.norm(np.gradient(c, axis=0), axis=-1) * take.fps > 0.2
        rel = take.skeleton[:, 4] - take.skeleton[:, 0]  # Head − Hip
        return np.linalg.norm(np.gradient(rel, axis=0), axis=-1)[moving].mean() * take.fps

    assert head_against_hip(plain) < 0.02
    assert 0.07 < head_against_hip(swaying) < 0.25
    np.testing.assert_array_equal(swaying.object_keypoints, plain.object_keypoints)
    assert take_stats(swaying)["rigid_bone_spread_m"] < 0.001
    assert Variation().manifest() == {} and Variation(gait_sway=1.0).manifest() == {
        "gait_sway": 1.0
    }
    with pytest.raises(ValueError, match=r"gait_sway must be in \[0, 3\], got 4"):
        Variation(gait_sway=4)


def test_gait_while_moving_on_the_released_take(paper_sample_path):
    """The stepping statistics read the real push as it is (one swing of ~0.66 s inside the
    moving stretch, almost never both feet still) and a default synthetic push as slower-paced
    steps between spells of standing on both feet."""
    from capture.importers.paper import import_paper

    (real,) = import_paper(paper_sample_path)
    stats = take_stats(real)
    assert stats["swing_while_moving_s"] == pytest.approx([0.66], abs=0.03)
    assert stats["both_feet_still_while_moving"] < 0.05
    spec = next(s for s in dataset_specs(60, seed=2) if s.action is Action.PUSH_FORWARD)
    synthetic = take_stats(synthesize_take(spec, 2))
    assert synthetic["both_feet_still_while_moving"] > 0.1
    assert max(synthetic["swing_while_moving_s"]) < 0.5


def test_swing_scale_lengthens_each_swing():
    """`swing_scale`: each foot's swing while the object moves lasts longer (the released take's
    person swings for about 0.66 s, the default synthetic one for about 0.35 s); the object and
    the default takes are unchanged, and the scale is checked."""
    spec = next(
        s
        for s in dataset_specs(60, seed=2)
        if s.action is Action.PUSH_FORWARD and s.object_id.startswith("box")
    )
    plain, slow = synthesize_take(spec, 2), synthesize_take(spec, 2, Variation(swing_scale=1.5))
    swing_plain = np.median(take_stats(plain)["swing_while_moving_s"])
    swing_slow = np.median(take_stats(slow)["swing_while_moving_s"])
    assert 0.25 < swing_plain < 0.45
    assert swing_slow > 1.2 * swing_plain
    np.testing.assert_array_equal(slow.object_keypoints, plain.object_keypoints)
    assert Variation(swing_scale=1.5).manifest() == {"swing_scale": 1.5}
    with pytest.raises(ValueError, match=r"swing_scale must be in \[0.5, 3\], got 0.2"):
        Variation(swing_scale=0.2)


def test_walk_in_pushes_flow_from_walking():
    """`walk_in_fraction`: a forward push is walked into, as in the released take (the hip at
    0.47 m/s as the table starts), where a default push starts from standing; the hands still
    hold their grasp points and the synthesizer's limits hold. Other actions and the default
    takes are unchanged, and the fraction is checked."""

    specs = dataset_specs(60, seed=2)
    push = next(s for s in specs if s.action is Action.PUSH_FORWARD and s.object_id[:3] == "box")
    plain, walk_in = (
        synthesize_take(push, 2),
        synthesize_take(push, 2, Variation(walk_in_fraction=1.0)),
    )
    assert take_stats(plain)["hip_speed_at_onset_mps"] < 0.05
    stats = take_stats(walk_in)
    assert 0.3 < stats["hip_speed_at_onset_mps"] < 0.7
    (p10, _, p90) = dataset_stats([plain, walk_in])["push_hip_speed_at_onset_mps"]
    assert p10 < 0.1 < 0.3 < p90
    limits = Limits()
    assert stats["palm_to_grasp_max_m"] <= limits.palm_to_grasp_m
    assert stats["foot_skate_max_m"] <= limits.foot_skate_m
    assert stats["joint_speed_max"] <= limits.joint_speed_max
    assert stats["untouched_motion_fraction"] <= limits.untouched_motion_fraction
    tilt = next(s for s in specs if s.action is Action.TILT_LEFT)
    np.testing.assert_array_equal(
        synthesize_take(tilt, 2, Variation(walk_in_fraction=1.0)).skeleton,
        synthesize_take(tilt, 2).skeleton,
    )
    np.testing.assert_array_equal(
        synthesize_take(push, 2, Variation(walk_in_fraction=0.0)).skeleton, plain.skeleton
    )
    assert Variation(walk_in_fraction=0.5).manifest() == {"walk_in_fraction": 0.5}
    with pytest.raises(ValueError, match=r"walk_in_fraction must be in \[0, 1\], got 2"):
        Variation(walk_in_fraction=2)


def test_hip_speed_at_onset_on_the_released_take(paper_sample_path):
    """The released take's person walks into the push: the hip moves at about 0.47 m/s over
    the 0.3 s before the table first moves."""
    from capture.importers.paper import import_paper

    (real,) = import_paper(paper_sample_path)
    assert take_stats(real)["hip_speed_at_onset_mps"] == pytest.approx(0.47, abs=0.03)
