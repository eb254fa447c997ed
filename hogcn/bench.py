"""`hogcn bench …`: speed and memory goals live here, never in timed tests."""

import argparse
import os
import time

from capture.objects import Category, conceptual_model
from capture.physics import physics_client
from descriptors import cache
from descriptors.simulate import DIRECTIONS, SimulationSettings, impulse_response

DESCRIPTOR_GOAL_S = 20.0  # all six categories on 2 cores


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks (speed and memory goals)")
    bsub = p.add_subparsers(dest="target", required=True, metavar="TARGET")
    d = bsub.add_parser("descriptors", help="descriptor build time and cost per simulation")
    d.add_argument("--repeats", type=int, default=3, help="timed builds per worker count")
    d.add_argument("--json", action="store_true", help="print one JSON document")
    d.set_defaults(run=bench_descriptors)
    register_model(bsub)
    register_train(bsub)
    from hogcn import bench_http, bench_server

    bench_server.register(bsub)
    bench_http.register(bsub)


def _best_of(repeats: int, fn) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def bench_descriptors(args: argparse.Namespace) -> int:
    from hogcn.cli import emit

    settings = SimulationSettings()
    builds = {
        w: _best_of(args.repeats, lambda w=w: cache.build(settings, workers=w)) for w in (1, 2)
    }

    # Cost of one impulse response (settle + push + horizon) on the chair, single process.
    model = conceptual_model(Category.CHAIR)
    with physics_client() as client:
        n = 20
        start = time.perf_counter()
        for i in range(n):
            impulse_response(model, i % 12, i % len(DIRECTIONS), settings, client=client)
        per_sim = (time.perf_counter() - start) / n
    steps = round(settings.settle_s / settings.time_step_s) + settings.horizon_steps
    sims = len(Category) * 12 * len(DIRECTIONS)
    doc = {
        "simulations": sims,
        "steps_per_simulation": steps,
        "build_s": {f"workers_{w}": round(t, 3) for w, t in builds.items()},
        "per_simulation_ms": round(per_sim * 1e3, 3),
        "per_step_us": round(per_sim / steps * 1e6, 2),
        "goal_s": DESCRIPTOR_GOAL_S,
        "goal_met": min(builds.values()) < DESCRIPTOR_GOAL_S,
        "cpus": os.cpu_count(),
        "repeats": args.repeats,
    }
    text = "\n".join(
        [
            f"descriptors: {sims} simulations of {steps} steps each ({os.cpu_count()} CPUs, best of {args.repeats})",
            *[f"  build, {w} worker{'s' if w > 1 else ''}: {t:6.2f} s" for w, t in builds.items()],
            f"  one simulation: {per_sim * 1e3:.2f} ms ({per_sim / steps * 1e6:.1f} µs per step)",
            f"  goal: all six under {DESCRIPTOR_GOAL_S:.0f} s: {'met' if doc['goal_met'] else 'NOT met'}",
        ]
    )
    emit(doc, as_json=args.json, text=text)
    return 0


def _checkpoints_parser(bsub, name: str, help: str, run) -> argparse.ArgumentParser:
    """A benchmark of the learned methods: a folder of checkpoints and --json."""
    p = bsub.add_parser(name, help=help)
    p.add_argument(
        "--checkpoints", type=str, default=None, help="folder of checkpoints (default: bundled)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(run=run)
    return p


def register_model(bsub) -> None:
    m = _checkpoints_parser(
        bsub,
        "model",
        "parameters, FLOPs, latency and throughput of each learned method",
        bench_model,
    )
    m.add_argument("--repeats", type=int, default=50, help="timed single-window calls")


def register_train(bsub) -> None:
    t = _checkpoints_parser(
        bsub,
        "train",
        "time and FLOPs of one training step of each learned method (batch 32)",
        bench_train,
    )
    t.add_argument("--steps", type=int, default=40, help="timed steps per method and layout")


def bench_train(args: argparse.Namespace) -> int:
    """One optimiser step (forward, the loss of Eq. 1, backward, Adam) at the training batch
    size, on each bundled checkpoint's architecture, in fp32 and under bf16 autocast
    (`TrainConfig.precision`), and for the HO-GCN variants also in the other layout of their
    graph convolutions; and the epoch it implies on the checkpoint's data: its training
    windows in steps, and its validation pass as `model.train` runs it (an export of the
    weights to ONNX Runtime, then its validation windows in batches; the same for both layouts)."""
    import math
    from pathlib import Path

    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from hogcn.cli import emit
    from model.hogcn import HOGCN
    from model.methods import Method, build
    from model.predictor import CHECKPOINTS
    from model.runtime import probe_inputs
    from model.train import (
        PRECISIONS,
        VAL_BATCH,
        TrainConfig,
        adam,
        load_checkpoint,
        losses,
        training_forward,
        validation_runner,
    )

    folder = Path(args.checkpoints) if args.checkpoints else CHECKPOINTS
    n = TrainConfig().batch_size
    peaks = {name: _matmul_gflops(dtype) for name, dtype in PRECISIONS.items()}
    val_human, val_keypoints, val_category = probe_inputs(VAL_BATCH)
    human, keypoints, category = probe_inputs(n)
    batch = {
        "human_in": human, "keypoints_in": keypoints, "category": category,
        "human_out": human[:, :, -1:].permute(0, 2, 3, 1).expand(n, 10, 21, 3).contiguous(),
        "keypoints_out": keypoints[:, :, -1:].permute(0, 2, 3, 1).expand(n, 10, 12, 3).contiguous(),
        "delta": torch.zeros(n, 10, 6), "moving": torch.ones(n, 10),
    }  # fmt: skip
    descriptors = None
    rows = []
    for method in Method:
        path = folder / f"{method.value}.pt"
        if not method.learned or not path.is_file():
            continue
        if descriptors is None:
            from descriptors import cache

            descriptors = cache.load()
        doc = load_checkpoint(path)
        model, _ = build(method, descriptors, doc["model_config"])
        # The validation pass: its runner made anew each epoch (an export, where it runs in ONNX
        # Runtime), then its batches.
        val_setup_ms, _ = _latency(lambda m=model: validation_runner(m, "cpu").close(), 3, warmup=0)
        run = validation_runner(model, "cpu")
        val_p50, _ = _latency(
            lambda r=run: r(val_human, val_keypoints, val_category), max(3, args.steps // 4)
        )
        run.close()
        val_batches = math.ceil(doc.get("val_windows", 0) / VAL_BATCH)
        val_s = (val_setup_ms + val_batches * val_p50) / 1e3
        # (layout, node_major, precision): each method's own layout in both precisions, and the
        # HO-GCN variants' other layout in fp32.
        if isinstance(model, HOGCN):
            runs = [("node-major", True, "fp32"), ("node-major", True, "bf16"),
                    ("channels-first", False, "fp32")]  # fmt: skip
        else:
            runs = [("-", None, "fp32"), ("-", None, "bf16")]
        for layout, node_major, precision in runs:
            model.train()
            optimizer = adam(model, TrainConfig().lr)
            kwargs = {} if node_major is None else {"node_major": node_major}

            def step(m=model, o=optimizer, kw=kwargs, p=precision) -> None:
                loss, _ = losses(training_forward(m, batch, p, **kw), batch)
                o.zero_grad(set_to_none=True)
                loss.backward()
                o.step()

            with FlopCounterMode(display=False) as counter:
                step()
            flops = counter.get_total_flops()
            p50, _ = _latency(step, args.steps)
            steps = math.ceil(doc.get("train_windows", 0) / n)
            rows.append({
                "method": method.value, "layout": layout, "precision": precision,
                "mflops_per_step": round(flops / 1e6, 1),
                "step_ms_p50": round(p50, 2),
                "flops_fraction_of_matmul": round(flops / (p50 / 1e3) / (peaks[precision] * 1e9), 4),
                "steps_per_epoch": steps, "val_backend": run.backend.value,
                "val_setup_ms": round(val_setup_ms, 1), "val_ms_p50": round(val_p50, 1),
                "val_batches": val_batches, "val_s": round(val_s, 2),
                "epoch_s": round(steps * p50 / 1e3 + val_s, 1),
            })  # fmt: skip
    doc = {
        **{f"matmul_gflops_{p}": round(g, 1) for p, g in peaks.items()},
        "threads": torch.get_num_threads(),
        "batch_size": n,
        "methods": rows,
    }
    lines = [
        f"dense matmul: fp32 {peaks['fp32']:.1f}, bf16 {peaks['bf16']:.1f} GFLOP/s "
        f"({torch.get_num_threads()} threads; each step's share is of its own precision's); "
        f"one training step at batch {n} (forward, loss, backward, Adam), median of {args.steps}; "
        f"validation as training runs it ({_validation_words(rows)}, then batches of {VAL_BATCH}); "
        "an epoch is both",
        f"{'method':<14} {'layout':<15} {'precision':<9} {'MFLOP/step':>11} {'step ms':>8} {'of matmul':>10} "
        f"{'(steps)':>8} {'val s':>6} {'epoch s':>8}",
    ]
    for r in rows:
        lines.append(f"{r['method']:<14} {r['layout']:<15} {r['precision']:<9} {r['mflops_per_step']:>11,} {r['step_ms_p50']:>8} "
                     f"{r['flops_fraction_of_matmul']:>10.1%} {r['steps_per_epoch']:>8} {r['val_s']:>6.1f} "
                     f"{r['epoch_s']:>8}")  # fmt: skip
    emit(doc, as_json=args.json, text="\n".join(lines))
    return 0


def _matmul_gflops(dtype) -> float:
    """GFLOP/s of a dense 1024² matmul in `dtype`, best of 10: what the machine can do at best."""
    import torch

    a, b = torch.randn(1024, 1024, dtype=dtype), torch.randn(1024, 1024, dtype=dtype)
    return 2 * 1024**3 / (min(_latency(lambda: a @ b, 10)) / 1e3) / 1e9


def _validation_words(rows: list[dict]) -> str:
    backends = {r["val_backend"] for r in rows}
    if backends == {"onnx"}:
        return "an export of the weights to ONNX Runtime"
    return "eager PyTorch" if backends == {"torch"} else "ONNX Runtime or eager PyTorch"


def _latency(fn, repeats: int, warmup: int = 5) -> tuple[float, float]:
    """Median and 99th percentile (ms) of `repeats` calls of `fn`, after `warmup` calls."""
    import numpy as np

    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.percentile(times, 50) * 1e3), float(np.percentile(times, 99) * 1e3)


def bench_model(args: argparse.Namespace) -> int:
    from pathlib import Path

    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from hogcn.cli import emit
    from model.methods import Method
    from model.predictor import CHECKPOINTS, Predictor
    from model.runtime import Backend, onnx_available, probe_inputs, resolve, runner

    folder = Path(args.checkpoints) if args.checkpoints else CHECKPOINTS
    # A dense matmul of the same precision, in the same run: what the machine can do at best.
    peak_gflops = _matmul_gflops(torch.float32)
    backends = [Backend.TORCH] + ([Backend.ONNX] if onnx_available() else [])
    rows = []
    for method in Method:
        path = folder / f"{method.value}.pt"
        if not method.learned or not path.is_file():
            continue
        model = Predictor.load(method, path, backend="torch").model
        params = sum(p.numel() for p in model.parameters())
        x1 = probe_inputs(1)
        with torch.inference_mode(), FlopCounterMode(display=False) as counter:
            model(x1[0], x1[1], None, x1[2])
        flops = counter.get_total_flops()
        probe = probe_inputs(256)
        reference = runner(model, Backend.TORCH)(*probe)
        for backend in backends:
            run = runner(model, backend)
            p50, p99 = _latency(lambda r=run, x=x1: r(*x), args.repeats)
            throughput = {}
            for n in (32, 256):
                xn = probe_inputs(n)
                t50, _ = _latency(lambda r=run, x=xn: r(*x), max(5, args.repeats // 10))
                throughput[n] = n / (t50 / 1e3)
            out = run(*probe)
            # Error added over eager fp32, as MPJPE (mean joint distance), mm.
            added_h = float((out["human"] - reference["human"]).norm(dim=-1).mean()) * 1e3
            added_d = float((out["delta"] - reference["delta"]).abs().max()) * 1e3
            rows.append({
                "method": method.value, "backend": backend.value, "parameters": params,
                "mflops_per_window": round(flops / 1e6, 2),
                "p50_ms_b1": round(p50, 3), "p99_ms_b1": round(p99, 3),
                "windows_per_s_b32": round(throughput[32]), "windows_per_s_b256": round(throughput[256]),
                "flops_fraction_of_matmul_b256": round(flops * throughput[256] / (peak_gflops * 1e9), 4),
                "added_mpjpe_h_mm": round(added_h, 5), "added_delta_max_milli": round(added_d, 5),
            })  # fmt: skip
    doc = {
        "matmul_gflops_fp32": round(peak_gflops, 1),
        "threads": torch.get_num_threads(),
        "predictor_default_backend": resolve().value,
        "methods": rows,
    }
    head = (f"{'method':<14} {'backend':<7} {'params':>9} {'MFLOP/win':>10} {'p50 ms':>7} {'p99 ms':>7} "
            f"{'win/s b32':>10} {'win/s b256':>11} {'of matmul':>10} {'+MPJPE-H mm':>12}")  # fmt: skip
    lines = [
        f"dense fp32 matmul: {peak_gflops:.1f} GFLOP/s ({torch.get_num_threads()} threads); "
        f"Predictor.load() uses {doc['predictor_default_backend']}",
        head,
    ]
    for r in rows:
        lines.append(f"{r['method']:<14} {r['backend']:<7} {r['parameters']:>9,} {r['mflops_per_window']:>10} "
                     f"{r['p50_ms_b1']:>7} {r['p99_ms_b1']:>7} {r['windows_per_s_b32']:>10,} "
                     f"{r['windows_per_s_b256']:>11,} {r['flops_fraction_of_matmul_b256']:>10.1%} "
                     f"{r['added_mpjpe_h_mm']:>12.5f}")  # fmt: skip
    emit(doc, as_json=args.json, text="\n".join(lines))
    return 0
