"""The take format: exact keys, and loading that validates and explains."""

import dataclasses

import numpy as np
import pytest

from capture import take as tk
from capture.importers.paper import import_paper
from capture.windows import load_windows


@pytest.fixture(scope="module")
def real_take(paper_sample_path):
    (t,) = import_paper(paper_sample_path)
    return t


def test_round_trip_with_exact_keys(real_take, tmp_path):
    path = tk.save(real_take, tmp_path / "t.npz")
    with np.load(path, allow_pickle=False) as f:
        assert set(f.files) == tk.REQUIRED_KEYS
    back = tk.load(path)
    np.testing.assert_array_equal(back.skeleton, real_take.skeleton)
    np.testing.assert_array_equal(back.object_keypoints, real_take.object_keypoints)
    assert back.meta == real_take.meta and back.fps == 120.0


def test_millimetres_given_as_metres_are_named(real_take):
    bad = dataclasses.replace(real_take, skeleton=real_take.skeleton * 1000)
    with pytest.raises(tk.TakeError, match="millimetres given as metres"):
        tk.validate(bad)


def test_a_stretched_limb_names_the_bone(real_take):
    skel = real_take.skeleton.copy()
    skel[200:, 14] += np.float32([0.0, 0.0, -0.05])  # LShin drops 5 cm: the thigh stretches
    with pytest.raises(tk.TakeError, match=r"bone (LThigh-LShin|LShin-LFoot) varies by \d+ mm"):
        tk.validate(dataclasses.replace(real_take, skeleton=skel))


def test_nan_at_a_captured_frame_is_named_but_a_marked_gap_is_fine(real_take):
    skel = real_take.skeleton.copy()
    skel[17, 3] = np.nan
    with pytest.raises(tk.TakeError, match="frame 17"):
        tk.validate(dataclasses.replace(real_take, skeleton=skel))
    valid = real_take.valid.copy()
    valid[17] = False
    tk.validate(dataclasses.replace(real_take, skeleton=skel, valid=valid))


def test_shapes_dtypes_and_rates_are_named(real_take):
    with pytest.raises(tk.TakeError, match="object_keypoints has shape"):
        tk.validate(
            dataclasses.replace(real_take, object_keypoints=real_take.object_keypoints[:, :11])
        )
    with pytest.raises(tk.TakeError, match="moving has dtype"):
        tk.validate(dataclasses.replace(real_take, moving=real_take.moving.astype(np.float64)))
    with pytest.raises(tk.TakeError, match=r"fps is 0\.0"):
        tk.validate(dataclasses.replace(real_take, fps=0.0))


def test_files_with_wrong_keys_versions_or_pickles_are_refused(real_take, tmp_path):
    good = tk.save(real_take, tmp_path / "good.npz")
    with np.load(good) as f:
        arrays = {k: f[k] for k in f.files}
    np.savez(tmp_path / "extra.npz", **arrays, notes=np.array("hi"))
    with pytest.raises(tk.TakeError, match=r"unexpected keys \['notes'\]"):
        tk.load(tmp_path / "extra.npz")
    np.savez(tmp_path / "v2.npz", **(arrays | {"format_version": np.int64(2)}))
    with pytest.raises(tk.TakeError, match="format_version 2"):
        tk.load(tmp_path / "v2.npz")
    np.savez(tmp_path / "pickled.npz", **(arrays | {"meta": np.array([{"a": 1}], dtype=object)}))
    with pytest.raises(tk.TakeError, match="not a readable take file"):
        tk.load(tmp_path / "pickled.npz")


def test_meta_checks_object_and_category():
    with pytest.raises(tk.TakeError, match="'sofa1' is not in the catalogue"):
        tk.TakeMeta(actor="a", action="push", source="x", object="sofa1")
    with pytest.raises(tk.TakeError, match="disagrees"):
        tk.TakeMeta(actor="a", action="push", source="x", object="chair1", category="table")
    assert tk.TakeMeta(actor="a", action="push", source="x", object="box7").category == "box"


def test_manifest_lists_takes(real_take, tmp_path):
    tk.save(real_take, tmp_path / "a.npz")
    tk.write_manifest(tmp_path)
    m = tk.read_manifest(tmp_path)
    assert m["takes"][0]["file"] == "a.npz" and m["takes"][0]["object"] == "table1"
    # The windows cache that training leaves beside the takes is not a take: writing the
    # manifest again (as `hogcn data synth` into the same folder does) still lists one.
    load_windows(tmp_path)
    assert [p.name for p in tmp_path.glob("*.npz")] != ["a.npz"]
    tk.write_manifest(tmp_path)
    assert [t["file"] for t in tk.read_manifest(tmp_path)["takes"]] == ["a.npz"]
    with pytest.raises(tk.TakeError, match=r"no manifest\.json"):
        tk.read_manifest(tmp_path / "nowhere")


def test_writes_are_whole_and_writers_at_once_keep_out_of_each_others_way(real_take, tmp_path):
    from capture.files import replacing

    target = tmp_path / "a.npz"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), replacing(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("the writer died")
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["a.npz"]
    with replacing(target) as one, replacing(target) as two:
        assert one != two and one.name.startswith(".") and one.suffix == ".npz"
        one.write_bytes(b"one")
        two.write_bytes(b"two")
    assert target.read_bytes() == b"one" and [p.name for p in tmp_path.iterdir()] == ["a.npz"]

    # Two trainings building one folder's windows cache at once: the second starts while the
    # first is writing it, and each gets the windows.
    folder = tmp_path / "data"
    tk.save(real_take, folder / "a.npz")
    tk.write_manifest(folder)
    save, calls = np.savez, []

    def save_and_let_another_build(file, *args, **kwargs):
        save(file, *args, **kwargs)
        calls.append(file)
        if len(calls) == 1:
            assert tk.take_files(folder) == [folder / "a.npz"]  # not the write under way
            calls.append(len(load_windows(folder)))

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(np, "savez", save_and_let_another_build)
        n = len(load_windows(folder))
    assert n > 0 and calls[2] == n
    assert len(load_windows(folder)) == n
    assert len([p for p in folder.iterdir() if p.suffix == ".npz"]) == 2  # the take, the cache
    from viewer.replay import load_takes

    assert list(load_takes(folder, real=False)) == ["a"]  # the viewer replays the take alone
