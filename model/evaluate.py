"""`hogcn eval`: every method on the seen-test and unseen sets, as the paper's Tables II and III,
on the paper's protocol (object at rest at frame K) and on all windows, plus per action and per
object, and on the released real take beside the simple baselines; with `--hold-out`, on a
whole category the learned methods were trained without (`evaluate_hold_out`).

Results of several seeds of one method (checkpoints `<method>.pt`, `<method>-seed<S>.pt`) are
given as mean ± std over the seeds.
"""

import json
from pathlib import Path

import numpy as np

from capture.objects import resolve_category
from capture.windows import OBSERVED, Split, SplitMode, Windows, load_windows, split_windows
from model.methods import Method
from model.metrics import bootstrap_ci, prediction_errors, summarize
from model.predictor import Predictor

METRICS = {"trans_mm": "Trans. Err. (mm)", "rot_mrad": "Rot. Err. (10⁻³ rad)",
           "mpjpe_o_mm": "MPJPE-O (mm)", "mpjpe_h_mm": "MPJPE-H (mm)"}  # fmt: skip
ORDER = [Method.ZERO_VELOCITY, Method.CONSTANT_VELOCITY, Method.DAMPED_VELOCITY, Method.CTE, Method.CAHMP,
         Method.BASEGCN, Method.HOGCN_NODESC, Method.HOGCN_ONEHOT, Method.HOGCN]  # fmt: skip


def predictors(checkpoints: Path) -> dict[Method, list[Predictor]]:
    """Every method with a checkpoint in the folder (all seeds), and the simple baselines."""
    out: dict[Method, list[Predictor]] = {m: [Predictor.load(m)] for m in ORDER if not m.learned}
    for m in ORDER:
        if m.learned:
            paths = sorted(checkpoints.glob(f"{m.value}.pt")) + sorted(
                checkpoints.glob(f"{m.value}-seed*.pt")
            )
            if paths:
                out[m] = [Predictor.load(m, p) for p in paths]
    return out


def window_errors(predictor: Predictor, w: Windows, batch: int = 512) -> dict[str, np.ndarray]:
    """Errors (N, 10) per metric of one predictor on windows."""
    if len(w) == 0:
        return {k: np.zeros((0, 10)) for k in METRICS}
    parts = []
    for s in range(0, len(w), batch):
        sl = slice(s, s + batch)
        p = predictor.predict(w.human[sl, :OBSERVED], w.keypoints[sl, :OBSERVED], w.objects[sl])
        parts.append(prediction_errors(p, w.human[sl], w.keypoints[sl], w.delta[sl]))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _cell(values: list[float]) -> str:
    return (
        f"{values[0]:.1f}" if len(values) == 1 else f"{np.mean(values):.1f} ± {np.std(values):.1f}"
    )


def table_ii(results: dict[Method, list[dict]], title: str) -> str:
    """Per frame 0.1–1.0 s, short, long and mean: one row per metric and method."""
    if not any(len(r["trans_mm"]) for runs in results.values() for r in runs):
        return f"**{title}**\n\n(no windows)"
    head = (
        "| Metric | Method | "
        + " | ".join(f"{0.1 * (i + 1):.1f}s" for i in range(10))
        + " | Short | Long | Mean |"
    )
    lines = [f"**{title}**", "", head, "|" + "---|" * 15]
    for key, label in METRICS.items():
        for m, runs in results.items():
            s = [summarize(r[key]) for r in runs]
            cells = [_cell([x["per_frame"][i] for x in s]) for i in range(10)]
            cells += [_cell([x[k] for x in s]) for k in ("short", "long", "mean")]
            lines.append(f"| {label} | {m.value} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table_means(results: dict[Method, dict[str, list[dict]]], title: str, groups: list[str]) -> str:
    """Mean over the 10 frames per group (object, action, …): one row per method and metric."""
    lines = [
        f"**{title}**",
        "",
        "| Metric | Method | " + " | ".join(groups) + " |",
        "|" + "---|" * (len(groups) + 2),
    ]
    for key, label in METRICS.items():
        for m, by_group in results.items():
            cells = [
                _cell([float(r[key].mean()) for r in by_group[g]]) if by_group.get(g) else "—"
                for g in groups
            ]
            lines.append(f"| {label} | {m.value} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def evaluate(
    checkpoints: str | Path,
    data: str | Path,
    out: str | Path,
    *,
    real: list[Path] | None = None,
    human_only: list[Path] | None = None,
) -> dict:
    checkpoints, out = Path(checkpoints), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    w = load_windows(data)
    splits = split_windows(w, SplitMode.TAKE)
    preds = predictors(checkpoints)
    doc: dict = {"methods": {m.value: len(p) for m, p in preds.items()}, "tables": {}}
    md = ["# Evaluation", "", f"Dataset `{data}`; checkpoints `{checkpoints}`; seeds per method: "
          + ", ".join(f"{m.value} {len(p)}" for m, p in preds.items()), ""]  # fmt: skip
    for protocol, mask in (
        ("at rest at K (the paper's protocol)", w.at_rest),
        ("all windows", np.ones(len(w), bool)),
    ):
        seen = w.subset(np.flatnonzero((splits == Split.TEST) & mask))
        unseen = w.subset(np.flatnonzero((splits == Split.UNSEEN) & mask))
        seen_res = {m: [window_errors(p, seen) for p in ps] for m, ps in preds.items()}
        md += [table_ii(seen_res, f"Table II: seen objects, {protocol} ({len(seen)} windows)"), ""]
        by_obj = {}
        for m, ps in preds.items():
            runs = [window_errors(p, unseen) for p in ps]
            groups = {
                o: [{k: v[unseen.objects == o] for k, v in r.items()} for r in runs]
                for o in ("chair3", "chair4")
            }
            groups["sample mean"] = runs
            by_obj[m] = groups
        md += [table_means(by_obj, f"Table III: unseen chairs, mean over 1 s, {protocol} ({len(unseen)} windows)",
                           ["chair3", "chair4", "sample mean"]), ""]  # fmt: skip
        actions = sorted(set(seen.actions))
        by_action = {m: {a: [{k: v[seen.actions == a] for k, v in r.items()} for r in runs] for a in actions}
                     for m, runs in seen_res.items()}  # fmt: skip
        md += [table_means(by_action, f"Per action, seen test, {protocol}", actions), ""]
        objects = sorted(set(seen.objects))
        by_object = {m: {o: [{k: v[seen.objects == o] for k, v in r.items()} for r in runs] for o in objects}
                     for m, runs in seen_res.items()}  # fmt: skip
        md += [table_means(by_object, f"Per object, seen test, {protocol}", objects), ""]
        doc["tables"][protocol] = {
            m.value: {k: [summarize(r[k]) for r in runs] for k in METRICS}
            for m, runs in seen_res.items()
        }
        _plot(seen_res, out / f"horizon_{'rest' if mask is w.at_rest else 'all'}.png", protocol)
    if real:
        md += [real_table(preds, real, doc), ""]
    if human_only:
        md += [human_only_table(preds, human_only, doc), ""]
    return _written(out, md, doc)


def evaluate_hold_out(
    checkpoints: str | Path, data: str | Path, out: str | Path, category: str
) -> dict:
    """`hogcn eval --hold-out CATEGORY`: every method on all windows of a category that the
    learned ones never saw (trained with `TrainConfig.hold_out`), beside the seen test windows
    of the other categories, at rest at K and on all windows, and per action on the category.
    Not the paper's protocol: its unseen objects are instances of seen categories."""
    checkpoints, out = Path(checkpoints), Path(out)
    category = resolve_category(category).value
    preds = predictors(checkpoints)
    for m, ps in preds.items():
        for p in ps:
            if m.learned and p.info["hold_out"] != category:
                raise ValueError(
                    f"checkpoint {p.info['checkpoint']} was trained with hold_out="
                    f"{p.info['hold_out']!r}, not {category!r}: it has seen that category"
                )
    w = load_windows(data)
    held = w.categories == category
    if not held.any():
        raise ValueError(f"dataset {data} has no windows of category {category!r}")
    others = (split_windows(w, SplitMode.TAKE) == Split.TEST) & ~held
    out.mkdir(parents=True, exist_ok=True)
    at_rest = f"{category}, at rest ({(held & w.at_rest).sum()})"
    groups = {
        at_rest: held & w.at_rest,
        f"{category}, all ({held.sum()})": held,
        f"other categories' test, at rest ({(others & w.at_rest).sum()})": others & w.at_rest,
        f"other categories' test, all ({others.sum()})": others,
    }
    results = {m: {g: [window_errors(p, w.subset(np.flatnonzero(mask)))
                       for p in ps] for g, mask in groups.items()} for m, ps in preds.items()}  # fmt: skip
    seeds = ", ".join(f"{m.value} {len(p)}" for m, p in preds.items())
    md = ["# Evaluation on a held-out category", "",
          f"Dataset `{data}`; checkpoints `{checkpoints}`, trained without any window of "
          f"{category}; seeds per method: {seeds}", "",
          table_means(results, f"{category}, never trained or validated on, beside the other "
                      "categories' test windows: mean over 1 s", list(groups)), ""]  # fmt: skip
    rest_actions = w.actions[groups[at_rest]]  # the rows of that group's errors
    actions = sorted(set(rest_actions))
    by_action = {m: {a: [{k: v[rest_actions == a] for k, v in r.items()} for r in runs[at_rest]]
                     for a in actions} for m, runs in results.items()}  # fmt: skip
    md += [table_means(by_action, f"{category} per action, at rest at K", actions), ""]
    doc = {
        "hold_out": category,
        "methods": {m.value: len(p) for m, p in preds.items()},
        "tables": {g: {m.value: {k: [float(r[k].mean()) for r in results[m][g]] for k in METRICS}
                       for m in preds} for g in groups},
    }  # fmt: skip
    return _written(out, md, doc)


def _written(out: Path, md: list[str], doc: dict) -> dict:
    """`results.md` and `results.json` in `out`; the document, with the Markdown file's path."""
    (out / "results.md").write_text("\n".join(md) + "\n")
    (out / "results.json").write_text(json.dumps(doc, indent=1))
    doc["markdown"] = str(out / "results.md")
    return doc


def real_table(preds: dict[Method, list[Predictor]], files: list[Path], doc: dict) -> str:
    """The released real take(s): every window, mean over 1 s, with 95 % bootstrap intervals."""
    from capture.importers.paper import import_paper
    from capture.windows import take_windows

    parts = [take_windows(t) for f in files for t in import_paper(f)]
    parts = [p for p in parts if p]
    w = Windows(**{k: np.concatenate([p[k] for p in parts]) for k in parts[0]},
                take=np.concatenate([np.full(len(p["human"]), i, np.int32) for i, p in enumerate(parts)]),
                take_names=tuple(f"real{i}" for i in range(len(parts))),
                take_objects=tuple("table1" for _ in parts), take_actions=tuple("push" for _ in parts),
                take_actors=tuple("actor5" for _ in parts))  # fmt: skip
    lines = [f"**The paper's released take ({len(w)} windows, all; mean over 1 s, 95 % bootstrap CI; "
             "seed 0, and every seed where there are more)**", "",
             "| Method | MPJPE-O (mm) | MPJPE-H (mm) | Trans. (mm) | MPJPE-O, every seed (mm) | MPJPE-H, every seed (mm) |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    doc["real"] = {}
    for m, ps in preds.items():
        runs = [window_errors(p, w) for p in ps]
        cells, entry = [], doc["real"].setdefault(m.value, {})
        for k in ("mpjpe_o_mm", "mpjpe_h_mm", "trans_mm"):
            per_window = runs[0][k].mean(1)
            lo, hi = bootstrap_ci(per_window)
            cells.append(f"{per_window.mean():.1f} [{lo:.1f}, {hi:.1f}]")
            entry[k] = [float(per_window.mean()), lo, hi]
        for k in ("mpjpe_o_mm", "mpjpe_h_mm"):
            seeds = [float(r[k].mean()) for r in runs]
            entry[k + "_seeds"] = seeds
            cells.append(
                ", ".join(f"{v:.1f}" for v in seeds)
                + (f" ({_cell(seeds)})" if len(seeds) > 1 else "")
            )
        lines.append(f"| {m.value} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


HUMAN_ONLY = (
    Method.ZERO_VELOCITY,
    Method.CONSTANT_VELOCITY,
    Method.DAMPED_VELOCITY,
    Method.BASEGCN,
)


def human_only_table(preds: dict[Method, list[Predictor]], files: list[Path], doc: dict) -> str:
    """Real takes without an object (the CMU capture): MPJPE-H of the methods that predict the
    human from the human alone (BaseGCN and the simple baselines), 95 % bootstrap intervals."""
    from capture.importers.bvh import import_bvh
    from capture.windows import human_windows

    human = np.concatenate([human_windows(import_bvh(f)) for f in files])
    # BaseGCN and the simple baselines' human predictions never read the object: give them an
    # all-zero one (the canonical frame is the human's).
    keypoints = np.zeros((len(human), OBSERVED, 12, 3), np.float32)
    lines = [f"**Human only: CMU capture ({len(human)} windows, all; MPJPE-H mean over 1 s, 95 % bootstrap CI)**",
             "", "| Method | MPJPE-H (mm) | at 0.1 s | at 1.0 s |", "|---|---|---|---|"]  # fmt: skip
    doc["human_only"] = {"files": [str(f) for f in files], "windows": len(human), "methods": {}}
    for m in HUMAN_ONLY:
        if m not in preds:
            continue
        p = preds[m][0].predict(human[:, :OBSERVED], keypoints, ["box"] * len(human))
        err = np.linalg.norm(p.human - human[:, OBSERVED:], axis=-1).mean(-1) * 1e3  # (N, 10)
        per_window = err.mean(1)
        lo, hi = bootstrap_ci(per_window)
        doc["human_only"]["methods"][m.value] = {"mpjpe_h_mm": [float(per_window.mean()), lo, hi],
                                                "per_frame": err.mean(0).tolist()}  # fmt: skip
        lines.append(f"| {m.value} | {per_window.mean():.1f} [{lo:.1f}, {hi:.1f}] | "
                     f"{err[:, 0].mean():.1f} | {err[:, -1].mean():.1f} |")  # fmt: skip
    return "\n".join(lines)


def _plot(results: dict[Method, list[dict]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.4))
    t = np.arange(1, 11) * 0.1
    for ax, (key, label) in zip(axes, METRICS.items(), strict=True):
        for m, runs in results.items():
            ax.plot(
                t,
                np.mean([summarize(r[key])["per_frame"] for r in runs], axis=0),
                marker=".",
                label=m.value,
            )
        ax.set_xlabel("horizon (s)")
        ax.set_title(label, fontsize=10)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"seen objects, {title}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
