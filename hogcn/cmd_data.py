"""`hogcn data …`: import, inspect, synthesize and cut captures into windows."""

import argparse
from pathlib import Path

from hogcn import cmd_import_bvh, cmd_import_motive


def register(sub) -> None:
    p = sub.add_parser("data", help="captures: import, inspect, synthesize, windows")
    dsub = p.add_subparsers(dest="action", required=True, metavar="ACTION")

    i = dsub.add_parser("inspect", help="what a capture file holds")
    i.add_argument("file", type=Path)
    i.add_argument("--json", action="store_true", help="print one JSON document")
    i.set_defaults(run=inspect)

    h = dsub.add_parser("import-hogcn", help="the paper's released .data files")
    h.add_argument(
        "paths", type=Path, nargs="+", metavar="PATH", help=".data files or folders of them"
    )
    h.add_argument("--out", type=Path, required=True, help="dataset folder to write")
    h.add_argument("--fps", type=float, default=120.0, help="capture rate (default 120 Hz)")
    h.add_argument(
        "--object", dest="object_id", help="instance id, where the file name does not tell"
    )
    h.add_argument("--actor", help="actor, where the file name does not tell")
    h.add_argument("--action", help="action, where the file name does not tell")
    h.add_argument("--json", action="store_true", help="print one JSON document")
    h.set_defaults(run=import_hogcn)

    cmd_import_motive.register(dsub)
    cmd_import_bvh.register(dsub)

    s = dsub.add_parser("synth", help="synthesize a dataset with the paper's structure")
    s.add_argument("--out", type=Path, required=True, help="dataset folder to write")
    s.add_argument(
        "--takes", type=int, default=508, help="number of takes (default 508, the paper's)"
    )
    s.add_argument("--seed", type=int, default=0)
    s.add_argument(
        "--workers", type=int, default=2, help="processes (the result does not depend on it)"
    )
    s.add_argument(
        "--cruise-fraction", type=float, default=0.0,
        help="share of pushes, pulls and moves at a steady speed rather than minimum jerk (default 0)",
    )  # fmt: skip
    s.add_argument(
        "--translation-scale", type=float, default=1.0,
        help="stretch the distances of pushes, pulls and moves (default 1)",
    )  # fmt: skip
    s.add_argument(
        "--gait-sway", type=float, default=0.0,
        help="pelvis bob, sway and surge and trunk pitch over each step; 1 as in the paper's "
        "released take (default 0)",
    )  # fmt: skip
    s.add_argument(
        "--swing-scale", type=float, default=1.0,
        help="lengthen each foot's swing (0.5 s by default); 1.3 as in the paper's released take",
    )  # fmt: skip
    s.add_argument(
        "--walk-in-fraction", type=float, default=0.0,
        help="share of forward pushes walked into without stopping, as in the paper's released "
        "take (default 0)",
    )  # fmt: skip
    s.add_argument(
        "--duration-scale", type=float, default=1.0,
        help="stretch the time pushes, pulls and moves take; with --translation-scale at the "
        "same value, the same speeds for longer (default 1)",
    )  # fmt: skip
    s.add_argument("--json", action="store_true", help="print one JSON document")
    s.set_defaults(run=synth)

    st = dsub.add_parser("stats", help="realism statistics, beside the paper's released take")
    st.add_argument("dir", type=Path, help="dataset folder")
    st.add_argument(
        "--real", type=Path, nargs="*", default=None, help="real .data files to compare with"
    )
    st.add_argument("--json", action="store_true", help="print one JSON document")
    st.set_defaults(run=stats)

    pl = dsub.add_parser("plot", help="draw takes side by side (PNG)")
    pl.add_argument("takes", type=Path, nargs="+", metavar="TAKE", help="take files (.npz)")
    pl.add_argument("--out", type=Path, required=True, help="PNG to write")
    pl.add_argument("--moments", type=int, default=6, help="frames per take (default 6)")
    pl.set_defaults(run=plot)

    w = dsub.add_parser(
        "windows", help="cut a dataset into windows and splits; counts beside the paper's"
    )
    w.add_argument("dir", type=Path, help="dataset folder")
    w.add_argument(
        "--split",
        choices=["take", "window"],
        default="take",
        help="take (default) or the paper's window-level split",
    )
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--json", action="store_true", help="print one JSON document")
    w.set_defaults(run=windows)


def inspect(args: argparse.Namespace) -> int:
    from capture.inspect import describe, describe_text
    from hogcn.cli import emit

    doc = describe(args.file)
    emit(doc, as_json=args.json, text=describe_text(doc))
    return 0


def _paper_files(paths: list[Path]) -> list[Path]:
    files = []
    for p in paths:
        if p.is_dir():
            files.extend(sorted(p.rglob("*.data")))
        elif p.is_file():
            files.append(p)
        else:
            raise ValueError(f"{p}: no such file or folder")
    if not files:
        raise ValueError(f"no .data files in {', '.join(map(str, paths))}")
    return files


def import_hogcn(args: argparse.Namespace) -> int:
    from capture.importers.paper import import_paper
    from capture.take import save, write_manifest
    from hogcn.cli import emit

    written = []
    for f in _paper_files(args.paths):
        takes = import_paper(
            f, fps=args.fps, object_id=args.object_id, actor=args.actor, action=args.action
        )
        for i, take in enumerate(takes):
            name = f.stem + (f"_{i}" if len(takes) > 1 else "") + ".npz"
            save(take, args.out / name)
            written.append({"file": name, "frames": take.num_frames, "object": take.meta.object,
                            "actor": take.meta.actor, "action": take.meta.action})  # fmt: skip
    write_manifest(args.out)
    emit({"out": str(args.out), "takes": written}, as_json=args.json,
         text="\n".join(f"{w['file']}: {w['frames']} frames, {w['object']}, {w['actor']}, {w['action']}"
                        for w in written))  # fmt: skip
    return 0


def synth(args: argparse.Namespace) -> int:
    import resource
    import time

    from tqdm import tqdm

    from capture.synth.synthesize import Variation, synthesize_dataset
    from hogcn.cli import emit

    variation = Variation(
        args.cruise_fraction,
        args.translation_scale,
        args.gait_sway,
        args.swing_scale,
        args.walk_in_fraction,
        args.duration_scale,
    )
    start = time.perf_counter()
    with tqdm(total=args.takes, desc="synth", unit="take", leave=False) as bar:
        manifest = synthesize_dataset(args.out, n_takes=args.takes, seed=args.seed, workers=args.workers,
                                      variation=variation, progress=bar.update)  # fmt: skip
    seconds = time.perf_counter() - start
    peak_mb = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024  # fmt: skip
    doc = {"out": str(args.out), "manifest": str(manifest), "takes": args.takes, "seed": args.seed,
           "workers": args.workers, "seconds": round(seconds, 1), "peak_rss_mb": round(peak_mb, 1)}  # fmt: skip
    emit(doc, as_json=args.json,
         text=f"wrote {args.takes} takes to {args.out} in {seconds:.1f} s ({args.workers} workers, "
         f"peak {peak_mb:.0f} MB per process)")  # fmt: skip
    return 0


def stats(args: argparse.Namespace) -> int:
    from capture.importers.paper import import_paper
    from capture.stats import Limits, dataset_stats
    from capture.take import load, read_manifest
    from hogcn.cli import emit

    manifest = read_manifest(args.dir)
    takes = [load(args.dir / e["file"]) for e in manifest["takes"]]
    real_files = args.real if args.real is not None else _default_real()
    real = [t for f in real_files for t in import_paper(f)]
    doc = {"dataset": dataset_stats(takes), "real": dataset_stats(real) if real else None,
           "real_files": [str(f) for f in real_files], "limits": Limits().__dict__}  # fmt: skip
    emit(doc, as_json=args.json, text=_stats_table(doc))
    return 0


def _default_real(pattern: str = "*.data") -> list[Path]:
    """The real recordings beside the project (`../shared/data/real`), if any."""
    here = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
    return sorted(here.glob(pattern))


def _stats_table(doc: dict) -> str:
    syn, real = doc["dataset"], doc["real"] or {}
    rows = [
        ("takes", "takes", None),
        ("take length mean ± std (s)", "duration_s", None),
        ("rigid bone length spread, worst (mm)", "rigid_bone_spread_mm", None),
        ("soft bone length spread, worst (mm)", "soft_bone_spread_mm", None),
        ("lowest joint (mm above floor)", "lowest_joint_mm", "≥ -10"),
        ("lowest keypoint (mm above floor)", "lowest_keypoint_mm", "≥ -10"),
        ("palm to grasp point in contact, max (mm)", "palm_to_grasp_max_mm", "≤ 30"),
        (
            "wrist to nearest keypoint while moving, p5/50/95 (mm)",
            "wrist_to_keypoint_while_moving_mm",
            None,
        ),
        (
            "head against hip while moving, median take (m/s)",
            "head_against_hip_while_moving_mps",
            None,
        ),
        ("foot swing while moving, p10/50/90 (s)", "swing_while_moving_s", None),
        (
            "both feet still while moving, median take (fraction)",
            "both_feet_still_while_moving",
            None,
        ),
        (
            "hip speed as a push starts, p10/50/90 (m/s)",
            "push_hip_speed_at_onset_mps",
            None,
        ),
        ("foot skating per planted stretch, max (mm)", "foot_skate_max_mm", "≤ 20"),
        ("joint speed p99, median take (m/s)", "joint_speed_p99", "≤ 3"),
        ("joint speed max (m/s)", "joint_speed_max", "≤ 8"),
        ("joint acceleration p99, median take (m/s²)", "joint_accel_p99", "≤ 60"),
        (
            "object moving untouched, beyond settling (fraction)",
            "untouched_motion_fraction",
            "≤ 0.01",
        ),
        ("frames with the object moving (fraction)", "moving_fraction", None),
    ]

    def fmt(v):
        if v is None:
            return "n/a"
        if isinstance(v, dict):
            return f"{v['mean']:.2f} ± {v['std']:.2f}"
        if isinstance(v, list):
            return "/".join(f"{x:.0f}" if abs(x) >= 100 else f"{x:.2g}" for x in v)
        return f"{v:.3g}" if isinstance(v, float) else str(v)

    cells = [
        (label, fmt(syn.get(key)), fmt(real.get(key)), limit or "") for label, key, limit in rows
    ]
    w = [
        max(len(c[i]) for c in [*cells, ("statistic", "dataset", "real sample", "")])
        for i in range(3)
    ]
    lines = [f"{'statistic':<{w[0]}}  {'dataset':>{w[1]}}  {'real sample':>{w[2]}}  limit"]
    lines += [f"{a:<{w[0]}}  {b:>{w[1]}}  {c:>{w[2]}}  {d}".rstrip() for a, b, c, d in cells]
    return "\n".join(lines)


def windows(args: argparse.Namespace) -> int:
    from capture.windows import (
        PAPER_COUNTS,
        SplitMode,
        coverage,
        load_windows,
        split_counts,
        split_windows,
    )
    from hogcn.cli import emit

    w = load_windows(args.dir)
    mode = SplitMode(args.split)
    splits = split_windows(w, mode, seed=args.seed)
    counts = split_counts(w, splits)
    doc = {"split": mode.value, "windows": len(w), "takes": len(w.take_names), "counts": counts,
           "paper": PAPER_COUNTS, "missing_from_splits": coverage(w, splits)}  # fmt: skip
    label = (
        "by take (no take in two splits)"
        if mode is SplitMode.TAKE
        else "by window (the paper's; overlapping windows of a take on both sides)"
    )
    lines = [f"{len(w)} windows from {len(w.take_names)} takes; split {label}",
             f"{'':<8} {'at rest at K':>12} {'all windows':>12} {'paper':>8}"]  # fmt: skip
    for k in ("train", "val", "test", "seen", "unseen"):
        lines.append(
            f"{k:<8} {counts['at_rest'][k]:>12,} {counts['all'][k]:>12,} {PAPER_COUNTS[k]:>8,}"
        )
    lacking = {k: v for k, v in doc["missing_from_splits"].items() if v}
    lines.append("every object and action in every split" if not lacking else f"missing: {lacking}")
    emit(doc, as_json=args.json, text="\n".join(lines))
    return 0


def plot(args: argparse.Namespace) -> int:
    from capture.plot import plot_takes
    from capture.take import load

    takes = []
    for p in args.takes:
        t = load(p)
        takes.append((f"{t.meta.source.split(':')[0]}: {t.meta.object}, {t.meta.action}", t))
    print(plot_takes(takes, args.out, moments=args.moments))
    return 0
