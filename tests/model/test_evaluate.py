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
