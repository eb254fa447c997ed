"""`hogcn bench model` and `hogcn bench train` as a user runs them: a table of every bundled
learned method, and the same numbers as one JSON document."""

import json
import shutil
import subprocess
import sys

from model.predictor import CHECKPOINTS

LEARNED = {"hogcn", "hogcn-nodesc", "basegcn", "hogcn-onehot", "cte", "cahmp"}


def hogcn(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hogcn", *args], capture_output=True, text=True,
                          timeout=300)  # fmt: skip


def test_bench_model_reports_every_learned_method():
    r = hogcn("bench", "model", "--repeats", "5", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["matmul_gflops_fp32"] > 0
    assert {row["method"] for row in doc["methods"]} == LEARNED
    for row in doc["methods"]:
        assert row["p50_ms_b1"] > 0 and row["windows_per_s_b256"] > 0, row
        assert row["added_mpjpe_h_mm"] < 1.0, row  # the fast path's added error: under 1 mm


def test_bench_train_times_both_layouts_and_precisions_of_the_same_work(tmp_path):
    r = hogcn("bench", "train", "--steps", "2", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["batch_size"] == 32
    assert doc["matmul_gflops_fp32"] > 0 and doc["matmul_gflops_bf16"] > 0
    rows = {(row["method"], row["layout"], row["precision"]): row for row in doc["methods"]}
    assert {m for m, _, _ in rows} == LEARNED
    for method in ("cte", "cahmp"):
        assert {k[1:] for k in rows if k[0] == method} == {("-", "fp32"), ("-", "bf16")}
    for method in ("hogcn", "hogcn-nodesc", "basegcn", "hogcn-onehot"):
        node, first = rows[method, "node-major", "fp32"], rows[method, "channels-first", "fp32"]
        bf16 = rows[method, "node-major", "bf16"]
        # The same function, so the same multiply-adds in either layout and precision.
        for other in (first, bf16):
            assert abs(node["mflops_per_step"] / other["mflops_per_step"] - 1) < 0.01, method
        assert node["steps_per_epoch"] > 100 and node["val_batches"] > 10
        # An epoch is its training steps and its validation pass.
        steps_s = node["steps_per_epoch"] * node["step_ms_p50"] / 1e3
        # (each figure rounded on its own: the epoch to 0.1 s, validation to 0.01 s, the step
        # to 0.01 ms)
        assert abs(node["epoch_s"] - (steps_s + node["val_s"])) < 0.1, node
        val_s = (node["val_setup_ms"] + node["val_batches"] * node["val_ms_p50"]) / 1e3
        assert abs(node["val_s"] - val_s) < 0.1, node
        # Validation runs as training runs it, on the path Predictor.load() serves, the same
        # for both layouts of the step.
        assert node["val_backend"] == "onnx" and node["val_setup_ms"] > 0, node
        assert first["val_s"] == node["val_s"] == bf16["val_s"], method
    assert {rows[m, "-", "fp32"]["val_backend"] for m in ("cte", "cahmp")} == {"torch"}
    # The table, on a folder of two checkpoints (the fastest of each kind).
    for name in ("basegcn.pt", "cte.pt"):
        shutil.copy(CHECKPOINTS / name, tmp_path / name)
    text = hogcn("bench", "train", "--steps", "1", "--checkpoints", str(tmp_path))
    assert text.returncode == 0, text.stderr
    lines = text.stdout.splitlines()
    assert [line.split()[:3] for line in lines[2:]] == [
        ["basegcn", "node-major", "fp32"], ["basegcn", "node-major", "bf16"],
        ["basegcn", "channels-first", "fp32"], ["cte", "-", "fp32"], ["cte", "-", "bf16"],
    ]  # fmt: skip
