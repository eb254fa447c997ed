"""`hogcn probe`: each probe changes the observed person only, in the way its name says."""

import json
import subprocess
import sys

import numpy as np
import pytest

from capture.skeleton import HIP
from model import Predictor
from model.probe import (
    LEGS,
    PAIRINGS,
    PARTS,
    PROBES,
    STILL_MM,
    UPPER,
    _relabellings,
    category_distance,
    category_distance_table,
    kinematic_matches,
    kinematics_table,
    neighbours,
    probe,
    probed_humans,
    still_object,
    still_object_table,
    transplant,
    transplanted,
    window_by_window,
)


@pytest.fixture(scope="module")
def real_windows(paper_sample_path):
    from capture.importers.paper import import_paper
    from capture.windows import take_windows

    (take,) = import_paper(paper_sample_path)
    return take_windows(take)


def test_probes_change_the_person_as_named(real_windows):
    human, kp = real_windows["human"][:, :10], real_windows["keypoints"][:, :10]
    p = probed_humans(human, kp)
    assert set(p) == set(PROBES)
    for h in p.values():
        assert h.shape == human.shape
        np.testing.assert_allclose(h[:, -1], human[:, -1], atol=1e-6)  # frame K is kept
    path = kp.mean(2) - kp[:, -1:].mean(2)  # the object's centre about frame K
    np.testing.assert_allclose(
        p["carried"] - human[:, -1:], np.repeat(path[:, :, None], 21, 2), atol=1e-6
    )
    np.testing.assert_allclose(np.ptp(p["frozen"], axis=1), 0.0)
    np.testing.assert_allclose(p["hip-locked"][:, :, HIP] - human[:, -1:, HIP], path, atol=1e-6)
    for name, rigid in (("rigid-legs", LEGS), ("rigid-upper", UPPER)):
        kept = [j for j in range(21) if j not in rigid]
        np.testing.assert_array_equal(p[name][:, :, kept], human[:, :, kept])
        about_hip = p[name][:, :, rigid] - p[name][:, :, HIP : HIP + 1]
        np.testing.assert_allclose(np.ptp(about_hip, axis=1), 0.0, atol=1e-6)


def test_a_method_that_ignores_the_person_is_unmoved(real_windows):
    r = probe(Predictor.load("constant-velocity"), real_windows, ["table1"] * 18)
    # The released take: the table moves steadily from window 10 on, ~0.45 m in each second.
    assert r["windows"] == list(range(10, 18))
    assert np.all((r["true_mm"] > 400) & (r["true_mm"] < 470))
    for name in PROBES:
        np.testing.assert_array_equal(r["predicted_mm"][name], r["predicted_mm"]["observed"])
    np.testing.assert_allclose(r["still_object_mm"], 0.0, atol=1e-3)  # it reads the object alone


def test_a_method_that_ignores_the_object_is_unmoved_by_holding_it_still(real_windows):
    r = probe(Predictor.load("basegcn"), real_windows, ["table1"] * 18)
    np.testing.assert_allclose(r["still_object_mm"], r["predicted_mm"]["observed"], atol=1e-3)
    assert r["predicted_mm"]["observed"].max() > 1.0  # it predicts the object from the person


def test_the_command_prints_one_json_document():
    out = subprocess.run(
        [sys.executable, "-m", "hogcn", "probe", "--method", "hogcn", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    (take,) = doc["takes"].values()
    assert doc["method"] == "hogcn" and set(take["predicted_mm"]) == set(PROBES)
    assert take["windows"] == list(range(10, 18))
    assert all(0 <= v < 2000 for k in PROBES for v in take["predicted_mm"][k])
    assert len(take["still_object_mm"]) == 8


def test_window_by_window_puts_the_method_beside_constant_velocity(real_windows):
    cv = window_by_window(Predictor.load("constant-velocity"), real_windows, ["table1"] * 18)
    np.testing.assert_allclose(cv["error_1s_mm"], cv["constant_velocity_1s_mm"])
    # At rest at frame K (windows 0-6) constant velocity predicts no travel: no direction, and
    # its error at 1 s is how far the table truly goes.
    assert np.all(cv["predicted_mm"][:7] < 1.0) and np.all(np.isnan(cv["angle_deg"][:7]))
    np.testing.assert_allclose(cv["error_1s_mm"][:7], cv["true_mm"][:7], rtol=0.05)
    # Pushed steadily (windows 10-17), the table keeps its heading.
    assert np.all(cv["angle_deg"][10:] < 15)
    hogcn = window_by_window(Predictor.load("hogcn"), real_windows, ["table1"] * 18)
    np.testing.assert_array_equal(hogcn["true_mm"], cv["true_mm"])
    np.testing.assert_allclose(hogcn["constant_velocity_1s_mm"], cv["error_1s_mm"])
    steady = probe(Predictor.load("hogcn"), real_windows, ["table1"] * 18)
    np.testing.assert_allclose(
        hogcn["predicted_mm"][steady["windows"]], steady["predicted_mm"]["observed"], rtol=1e-5
    )
    # Where HO-GCN anticipates the push (windows 5 and 6) it beats constant velocity at 1 s.
    assert np.all(hogcn["error_1s_mm"][5:7] < cv["error_1s_mm"][5:7])
    assert np.all(hogcn["error_1s_mm"] >= 0) and not np.allclose(
        hogcn["error_1s_mm"], cv["error_1s_mm"]
    )


def test_the_command_prints_every_window():
    out = subprocess.run(
        [sys.executable, "-m", "hogcn", "probe", "--method", "constant-velocity", "--windows", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    (take,) = json.loads(out.stdout)["takes"].values()
    rows = take["window_by_window"]
    assert all(len(v) == 18 for v in rows.values())
    assert rows["angle_deg"][0] is None and rows["angle_deg"][-1] is not None  # JSON has no NaN


@pytest.fixture(scope="module")
def table_push_dir(tmp_path_factory):
    """Two synthetic table pushes, both walked into, as a dataset folder."""
    from capture.synth.actions import Action
    from capture.synth.actors import ACTORS
    from capture.synth.synthesize import TakeSpec, Variation, synthesize_take, take_name
    from capture.take import save, write_manifest

    out = tmp_path_factory.mktemp("table_pushes")
    for i, obj in enumerate(("table1", "table2")):
        spec = TakeSpec(i, ACTORS[i], obj, Action.PUSH_FORWARD)
        save(synthesize_take(spec, 5, Variation(walk_in_fraction=1.0)), out / take_name(spec))
    write_manifest(out)
    return out


@pytest.fixture(scope="module")
def table_pushes(table_push_dir):
    """`table_push_dir`'s windows."""
    from capture.windows import load_windows

    return load_windows(table_push_dir)


def test_half_turn_relabelling_only_for_objects_that_have_one():
    from capture.objects import instance_model

    identity, turned = _relabellings("table1")
    np.testing.assert_array_equal(identity, np.arange(12))
    kp = instance_model("table1").keypoints
    np.testing.assert_allclose(kp[turned], kp * [-1, -1, 1], atol=1e-6)
    assert len(_relabellings("chair1")) == 1  # a chair has a front


def test_transplant_swaps_people_and_keeps_each_one_with_its_object(real_windows, table_pushes):
    """Each person keeps where they are against the object they came with, frame by frame
    (the synthetic object is fitted onto the real one at frame K, and the other way round);
    the objects are their own."""
    combos, counts = transplanted(real_windows, "table1", table_pushes)
    assert counts["real_windows"] == 8 and counts["pairs"] == 8 * counts["synthetic_windows"]
    assert list(combos) == [*PAIRINGS, *PARTS]
    (rh, rk), (sh_on_r, rk2), (rh_on_s, sk), (sh, sk2) = (combos[p] for p in PAIRINGS)
    np.testing.assert_array_equal(rk, rk2)
    np.testing.assert_array_equal(sk, sk2)

    def against_object(h, k):  # each joint's distance to each keypoint
        return np.linalg.norm(h[:, :, :, None] - k[:, :, None], axis=-1)

    # At frame K a person sits on the other object as on their own, up to the shapes' fit
    # (table1 onto table1 or table2: a few centimetres).
    fit = 0.08
    assert np.abs(against_object(sh_on_r, rk) - against_object(sh, sk))[:, -1].mean() < fit
    assert np.abs(against_object(rh_on_s, sk) - against_object(rh, rk))[:, -1].mean() < fit
    # The parts: the real person with the synthetic hip's path (the body rides along), or with
    # the synthetic legs or upper body as they move about the hip.
    hip_path, _ = combos[PARTS[0]]
    np.testing.assert_allclose(
        hip_path - hip_path[:, :, HIP : HIP + 1], rh - rh[:, :, HIP : HIP + 1], atol=1e-9
    )
    np.testing.assert_allclose(
        np.diff(hip_path[:, :, HIP], axis=1), np.diff(sh_on_r[:, :, HIP], axis=1), atol=1e-9
    )
    for name, joints in ((PARTS[1], LEGS), (PARTS[2], UPPER)):
        h, _ = combos[name]
        kept = [j for j in range(21) if j not in joints]
        np.testing.assert_array_equal(h[:, :, kept], rh[:, :, kept])
        np.testing.assert_allclose(h[:, :, joints] - h[:, :, HIP : HIP + 1],
                                   (sh_on_r - sh_on_r[:, :, HIP : HIP + 1])[:, :, joints], atol=1e-9)  # fmt: skip
    # A rigid move: the people keep their shape.
    for moved, own in ((sh_on_r, sh), (rh_on_s, rh)):
        bones = np.linalg.norm(moved[:, :, 1:] - moved[:, :, :1], axis=-1)
        np.testing.assert_allclose(bones, np.linalg.norm(own[:, :, 1:] - own[:, :, :1], axis=-1),
                                   atol=1e-6)  # fmt: skip


def test_a_method_that_ignores_the_person_is_unmoved_by_a_transplant(real_windows, table_pushes):
    r = transplant(Predictor.load("constant-velocity"), real_windows, "table1", table_pushes)
    t = r["predicted_mm"]
    assert t[PAIRINGS[0]] == pytest.approx(t[PAIRINGS[1]], abs=1e-3)
    assert t[PAIRINGS[2]] == pytest.approx(t[PAIRINGS[3]], abs=1e-3)
    assert all(t[p] == pytest.approx(t[PAIRINGS[0]], abs=1e-3) for p in PARTS)
    assert 300 < t[PAIRINGS[0]] < 500  # the real table's constant-velocity travel (~411 mm)
    assert 0 < r["synthetic_true_mm"] < 1500
    with pytest.raises(ValueError, match="8 real, 0 synthetic of category chair"):
        transplant(Predictor.load("constant-velocity"), real_windows, "chair1", table_pushes)


@pytest.mark.parametrize("method", ["hogcn", "cte", "cahmp"])
def test_a_synthetic_window_is_its_own_nearest_neighbour(real_windows, table_pushes, method):
    """Fed back as if it were real, a synthetic window finds itself (distance 0, its own speed,
    trend and travel); the real take's windows all get a finite distance and neighbours. The
    features are each method's own: the HO-GCN variants' and CAHMP's object head, C-TE's
    decoder."""
    w = table_pushes
    i = int(np.argmax(np.linalg.norm(np.diff(w.keypoints[:, 8:10].mean(2), axis=1), axis=-1)))
    one = {"human": w.human[i : i + 1], "keypoints": w.keypoints[i : i + 1]}
    hogcn = Predictor.load(method)
    r = neighbours(hogcn, one, str(w.objects[i]), w, k=1)
    (row,) = r["windows"]
    assert row["distance"] < 0.01 and r["typical_distance"] > 0  # cdist rounds at ~1e-3
    n = row["neighbours"]
    assert row["speed_mps"] > 0.05  # a moving window
    for key in ("speed_mps", "trend_mps", "true_mm", "predicted_mm"):
        assert n[key] == pytest.approx(row[key], rel=1e-3, abs=1e-3), key
    r = neighbours(hogcn, real_windows, "table1", w, k=5)
    assert len(r["windows"]) == 18 and r["synthetic_windows"] == len(w)
    assert all(np.isfinite(x["distance"]) and 0 <= x["neighbours"]["slowing"] <= 1
               for x in r["windows"])  # fmt: skip
    with pytest.raises(ValueError, match="'constant-velocity' has no object head"):
        neighbours(Predictor.load("constant-velocity"), real_windows, "table1", w)


def test_the_command_prints_neighbours(table_push_dir):
    out = subprocess.run(
        [sys.executable, "-m", "hogcn", "probe", "--method", "hogcn-nodesc", "--json",
         "--neighbours", str(table_push_dir)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    (take,) = json.loads(out.stdout)["takes"].values()
    assert len(take["neighbours"]["windows"]) == 18


def test_the_command_refuses_neighbours_of_a_method_without_features(tmp_path):
    # Refused before any work: the folder is not even read.
    out = subprocess.run(
        [sys.executable, "-m", "hogcn", "probe", "--method", "zero-velocity", "--neighbours",
         str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 2 and "--neighbours" in out.stderr and "'zero-velocity'" in out.stderr
    assert "Traceback" not in out.stderr and out.stdout == ""


def _with_copies(w, index: np.ndarray, instance: str, lift_m: float):
    """`w` and copies of its windows `index` as one more take, of `instance`, the object's
    keypoints raised by `lift_m`."""
    from capture.windows import Windows

    def more(a, b):
        return np.concatenate([a, b])

    return Windows(
        human=more(w.human, w.human[index]),
        keypoints=more(w.keypoints, w.keypoints[index] + np.float32([0, 0, lift_m])),
        delta=more(w.delta, w.delta[index]), moving=more(w.moving, w.moving[index]),
        at_rest=more(w.at_rest, w.at_rest[index]),
        take=more(w.take, np.full(len(index), len(w.take_names), w.take.dtype)),
        start_s=more(w.start_s, w.start_s[index]), take_names=(*w.take_names, "copy"),
        take_objects=(*w.take_objects, instance), take_actions=(*w.take_actions, "copy"),
        take_actors=(*w.take_actors, "copy"),
    )  # fmt: skip


def test_a_category_lies_as_far_as_its_windows_do_from_the_training_ones(table_pushes):
    """Trained on take 0, CAHMP (which reads no category) finds copies of take 1's windows
    relabelled as boxes exactly as far away as take 1's own, and predicts the same for them; with
    the copies' keypoints raised by a metre they lie farther. A category among the training
    windows is refused."""
    cahmp = Predictor.load("cahmp")
    reference, seen = np.flatnonzero(table_pushes.take == 0), np.flatnonzero(table_pushes.take == 1)
    same = category_distance(
        cahmp, _with_copies(table_pushes, seen, "box7", 0.0), "box", reference, seen
    )
    groups = same["groups"]
    assert same["category"] == "box" and same["training_windows"] == len(reference)
    assert groups["box"]["windows"] == groups["seen"]["windows"] == table_pushes.at_rest[seen].sum()
    assert groups["box"]["distance"] == pytest.approx(1.0) and groups["seen"]["distance"] == 1.0
    still = (
        np.linalg.norm(
            table_pushes.keypoints[seen, -1].mean(1) - table_pushes.keypoints[seen, 9].mean(1),
            axis=-1,
        )
        < STILL_MM / 1000
    )
    assert groups["box"]["still_windows"] == (still & table_pushes.at_rest[seen]).sum() > 0
    assert groups["box"]["still_predicted_mm"] == pytest.approx(groups["seen"]["still_predicted_mm"],
                                                                 abs=1e-3)  # fmt: skip
    raised = category_distance(
        cahmp, _with_copies(table_pushes, seen, "box7", 1.0), "box", reference, seen
    )
    assert raised["groups"]["box"]["distance"] > 2
    text = category_distance_table(raised, "cahmp")
    assert "trained without box" in text and f"{len(reference)} training windows" in text
    with pytest.raises(ValueError, match="the training windows hold 'table'"):
        category_distance(cahmp, table_pushes, "table", reference, seen)
    with pytest.raises(ValueError, match="'constant-velocity' has no object head"):
        category_distance(Predictor.load("constant-velocity"), table_pushes, "box", reference, seen)


def _moving_tables(speeds_and_future_steps: list[tuple[float, float]]):
    """Windows of table1 sliding along x: each observed at a steady speed (m/s), then moving by
    a steady step (m) per future frame."""
    from capture.objects import instance_model
    from capture.windows import OBSERVED, SAMPLE_S, Windows

    shape = instance_model("table1").keypoints
    paths = []
    for speed, future_step in speeds_and_future_steps:
        x = np.arange(20) * speed * SAMPLE_S
        x[OBSERVED:] = x[OBSERVED - 1] + np.arange(1, 11) * future_step
        paths.append(x)
    n = len(paths)
    offset = np.zeros((n, 20, 1, 3))
    offset[..., 0, 0] = np.asarray(paths)
    return Windows(
        human=np.zeros((n, 20, 21, 3), np.float32),
        keypoints=(shape[None, None] + offset).astype(np.float32),
        delta=np.zeros((n, 10, 6), np.float32), moving=np.zeros((n, 10), np.uint8),
        at_rest=np.zeros(n, bool), take=np.arange(n, dtype=np.int32),
        start_s=np.zeros(n, np.float32), take_names=tuple(f"t{i}" for i in range(n)),
        take_objects=("table1",) * n, take_actions=("push_forward",) * n,
        take_actors=("a",) * n,
    )  # fmt: skip


def test_kinematic_matches_summarise_the_objects_that_move_alike():
    """Ten synthetic tables at 0.4 m/s that keep going (400 mm in the next second), ten that
    slow to a crawl (100 mm) and ten at 0.1 m/s: a real table at 0.42 m/s is matched to the
    first twenty alone, whose mean travel is 250 mm and half of which keep their speed."""
    synthetic = _moving_tables([(0.4, 0.04)] * 10 + [(0.4, 0.01)] * 10 + [(0.1, 0.01)] * 10)
    real = _moving_tables([(0.42, 0.042), (0.0, 0.0)])
    r = kinematic_matches({"keypoints": real.keypoints}, "table1", synthetic)
    fast, still = r["windows"]
    assert r["synthetic_windows"] == 30 and r["category"] == "table"
    assert fast["speed_mps"] == pytest.approx(0.42, abs=1e-4)
    assert fast["trend_mps"] == pytest.approx(0.0, abs=1e-4)
    assert fast["true_mm"] == pytest.approx(420, abs=0.1)
    assert fast["constant_velocity_mm"] == pytest.approx(420, abs=0.1)
    assert fast["matches"] == 20
    assert fast["matched_true_mm"] == pytest.approx(250, abs=0.1)
    assert fast["matched_p90_mm"] == pytest.approx(400, abs=0.1)
    assert fast["matched_kept_speed"] == pytest.approx(0.5)
    # At rest: nothing here moves as slowly; too few matches give no summary.
    assert still["matches"] == 0 and still["matched_true_mm"] is None
    assert still["matched_kept_speed"] is None
    text = kinematics_table(r)
    assert "  250  " in text and "50%" in text and text.count("\n") == 3
    with pytest.raises(ValueError, match="category chair"):
        kinematic_matches({"keypoints": real.keypoints}, "chair1", synthetic)


def test_kinematic_matches_of_the_released_take(real_windows, table_pushes):
    """Every real window gets a row; the steady ones' constant-velocity travel is the table's
    ~0.4 m/s over a second; the windows at rest ask nothing of keeping a speed."""
    r = kinematic_matches(real_windows, "table1", table_pushes)
    assert len(r["windows"]) == 18
    for row in r["windows"][10:]:
        assert 350 < row["constant_velocity_mm"] < 520 and 400 < row["true_mm"] < 470
    assert all(row["matched_kept_speed"] is None for row in r["windows"][:7])


def test_the_command_prints_kinematics_and_refuses_a_folder_that_is_not_a_dataset(
    table_push_dir, tmp_path
):
    out = subprocess.run(
        [sys.executable, "-m", "hogcn", "probe", "--json", "--kinematics", str(table_push_dir)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    (take,) = json.loads(out.stdout)["takes"].values()
    assert len(take["kinematics"]["windows"]) == 18
    out = subprocess.run(
        [sys.executable, "-m", "hogcn", "probe", "--kinematics", str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"{tmp_path} is not a dataset: it has no manifest.json" in out.stderr


def test_holding_the_object_still_takes_its_motion_from_the_prediction(table_pushes):
    """Constant velocity reads the object alone: held still, it predicts no travel and errs by
    more; BaseGCN, which sees no object, predicts the same either way."""
    r = still_object(Predictor.load("constant-velocity"), table_pushes)
    assert r["windows"] > 0 and r["true_mm"] > 100
    assert r["observed"]["predicted_mm"] > 100 and r["still_object"]["predicted_mm"] < 1e-3
    assert r["still_object"]["mpjpe_o_mm"] > r["observed"]["mpjpe_o_mm"]
    b = still_object(Predictor.load("basegcn"), table_pushes)
    assert b["windows"] == r["windows"]
    assert b["still_object"] == pytest.approx(b["observed"], abs=1e-3)
    text = still_object_table(r, "constant-velocity")
    assert f"{r['windows']} synthetic windows" in text and "still object" in text
    with pytest.raises(ValueError, match=r"no window here has its object moving at 0\.3 m/s"):
        still_object(Predictor.load("constant-velocity"), table_pushes, np.array([0]))


def test_the_command_holds_the_test_splits_objects_still_or_says_why_not(table_push_dir, tmp_path):
    """Three pushes of one table: the take-level split gives one to testing, whose moving windows
    are probed. `table_push_dir`'s two takes both go to training: nothing to probe, said."""
    from capture.synth.actions import Action
    from capture.synth.actors import ACTORS
    from capture.synth.synthesize import TakeSpec, Variation, synthesize_take, take_name
    from capture.take import save, write_manifest

    for i in range(3):
        spec = TakeSpec(i, ACTORS[i], "table1", Action.PUSH_FORWARD)
        save(synthesize_take(spec, 11, Variation()), tmp_path / take_name(spec))
    write_manifest(tmp_path)
    command = [sys.executable, "-m", "hogcn", "probe", "--json", "--still-object"]
    out = subprocess.run([*command, str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)["still_object"]
    assert r["windows"] > 0 and r["true_mm"] > 0
    assert r["observed"]["mpjpe_o_mm"] > 0 and r["still_object"]["mpjpe_o_mm"] > 0
    out = subprocess.run(
        [*command, str(table_push_dir)], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"--still-object: {table_push_dir}'s test split: no window here" in out.stderr
