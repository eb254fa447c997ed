"""`hogcn eval` lays its tables out like the paper's, on both protocols, with the real take."""

import json
import subprocess
import sys

import pytest

from capture.synth.synthesize import synthesize_dataset


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return synthesize_dataset(
        tmp_path_factory.mktemp("eval") / "data", n_takes=24, seed=2, workers=2
    ).parent


def run_eval(checkpoints, data, out, real) -> dict:
    """`hogcn eval … --json` in a process of its own; its JSON document."""
    r = subprocess.run(
        [sys.executable, "-m", "hogcn", "eval", "--checkpoints", str(checkpoints), "--data", str(data),
         "--out", str(out), "--real", str(real), "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_tables_for_the_simple_baselines(data, tmp_path, paper_sample_path):
    empty = tmp_path / "checkpoints"
    empty.mkdir()
    out = tmp_path / "results"
    doc = run_eval(empty, data, out, paper_sample_path)
    assert set(doc["methods"]) == {"zero-velocity", "constant-velocity", "damped-velocity"}
    md = (out / "results.md").read_text()
    for heading in ("Table II: seen objects, at rest at K", "Table II: seen objects, all windows",
                    "Table III: unseen chairs", "Per action", "Per object", "released take"):  # fmt: skip
        assert heading in md, heading
    assert "| MPJPE-O (mm) | zero-velocity |" in md and "0.1s" in md and "Short" in md
    assert (out / "horizon_all.png").is_file()
    # Zero-velocity's object error can only grow with the horizon on average.
    zero = doc["tables"]["all windows"]["zero-velocity"]["mpjpe_o_mm"][0]["per_frame"]
    assert zero[0] <= zero[-1]
    assert len(doc["real"]["zero-velocity"]["mpjpe_o_mm"]) == 3  # mean and a 95 % interval


def test_the_real_take_gives_every_seed(data, tmp_path, paper_sample_path):
    """Seed 0 with its bootstrap interval, and beside it each seed's mean and their mean ± std."""
    import shutil

    from model.predictor import CHECKPOINTS

    ckpts = tmp_path / "checkpoints"
    ckpts.mkdir()
    for name in ("hogcn.pt", "hogcn-seed1.pt"):
        shutil.copy(CHECKPOINTS / name, ckpts / name)
    out = tmp_path / "results"
    real = run_eval(ckpts, data, out, paper_sample_path)["real"]
    seeds = real["hogcn"]["mpjpe_o_mm_seeds"]
    assert len(seeds) == 2 and seeds[0] == pytest.approx(real["hogcn"]["mpjpe_o_mm"][0])
    assert seeds[0] != seeds[1]  # two trainings, two answers
    assert len(real["zero-velocity"]["mpjpe_h_mm_seeds"]) == 1
    md = (out / "results.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| hogcn |") and "[" in line)
    a, b = seeds
    assert f"{a:.1f}, {b:.1f} ({(a + b) / 2:.1f} ± {abs(a - b) / 2:.1f})" in row


def test_a_held_out_category_stays_out_of_training_and_is_evaluated_alone(data, tmp_path):
    """`hogcn train --hold-out C` trains on no window of C; `hogcn eval --hold-out C` gives every
    method on all of C's windows beside the other categories' test windows, and refuses a
    checkpoint that has seen C."""
    import shutil

    import numpy as np

    from capture.windows import Split, SplitMode, load_windows, split_windows
    from model.methods import Method
    from model.predictor import CHECKPOINTS
    from model.train import TrainConfig, load_checkpoint, train

    w = load_windows(data)
    category = max(set(w.categories) - {"chair"}, key=lambda c: (w.categories == c).sum())
    held = w.categories == category
    ckpts = tmp_path / "held"
    small = {"human_channels": 8, "object_channels": 8, "fusion_channels": 8, "head_channels": 8}
    config = TrainConfig(max_epochs=1, split="window", hold_out=category)
    summary = train(Method.HOGCN, data, ckpts / "hogcn.pt", config, model_config=small,
                    progress=False)  # fmt: skip
    splits = split_windows(w, SplitMode.WINDOW)
    assert summary["train_windows"] == ((splits == Split.TRAIN) & ~held).sum()
    assert summary["val_windows"] == ((splits == Split.VAL) & ~held).sum()
    assert load_checkpoint(ckpts / "hogcn.pt")["train_config"]["hold_out"] == category

    r = subprocess.run(
        [sys.executable, "-m", "hogcn", "eval", "--checkpoints", str(ckpts), "--data", str(data),
         "--out", str(tmp_path / "results"), "--hold-out", category, "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["hold_out"] == category and doc["methods"]["hogcn"] == 1
    groups = set(doc["tables"])
    assert f"{category}, at rest ({(held & w.at_rest).sum()})" in groups
    assert f"{category}, all ({held.sum()})" in groups and len(groups) == 4
    for group in groups:
        errors = doc["tables"][group]["hogcn"]["mpjpe_o_mm"]
        assert len(errors) == 1 and np.isfinite(errors[0]) and errors[0] > 0
    md = (tmp_path / "results" / "results.md").read_text()
    assert f"{category} per action, at rest at K" in md and "| MPJPE-O (mm) | hogcn |" in md
    r = subprocess.run(
        [sys.executable, "-m", "hogcn", "eval", "--checkpoints", str(ckpts), "--data", str(data),
         "--out", str(tmp_path / "x"), "--hold-out", category, "--real", "take.data"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert (
        r.returncode == 2 and f"--hold-out {category} evaluates synthetic windows only" in r.stderr
    )
    assert "--real take.data" in r.stderr and not (tmp_path / "x").exists()

    # `hogcn probe --held-out`: how far the category lies from the checkpoint's training windows.
    probe = [sys.executable, "-m", "hogcn", "probe", "--json", "--held-out"]
    r = subprocess.run([*probe, str(data), "--checkpoint", str(ckpts / "hogcn.pt")],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    far = json.loads(r.stdout)["held_out"]
    assert far["category"] == category and set(far["groups"]) == {category, "seen"}
    assert far["training_windows"] == summary["train_windows"]
    assert far["groups"][category]["windows"] == (held & w.at_rest).sum()
    assert far["groups"]["seen"]["distance"] == 1.0 and far["groups"][category]["distance"] > 0
    r = subprocess.run([*probe, str(data)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "--held-out: checkpoint" in r.stderr and "was trained on every category" in r.stderr
    other = synthesize_dataset(tmp_path / "other", n_takes=1, seed=3, workers=1).parent
    r = subprocess.run([*probe, str(other), "--checkpoint", str(ckpts / "hogcn.pt")],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2 and f"--held-out: {other} is not the dataset checkpoint" in r.stderr

    seen = tmp_path / "seen"
    seen.mkdir()
    shutil.copy(CHECKPOINTS / "hogcn.pt", seen / "hogcn.pt")
    from model.evaluate import evaluate_hold_out

    with pytest.raises(ValueError, match=f"hold_out='', not '{category}': it has seen"):
        evaluate_hold_out(seen, data, tmp_path / "x", category)
    with pytest.raises(ValueError, match="got 'sofa'"):
        TrainConfig(hold_out="sofa")
    with pytest.raises(ValueError, match="'sofa' is neither an instance id"):
        evaluate_hold_out(ckpts, data, tmp_path / "x", "sofa")
