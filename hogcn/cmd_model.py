"""`hogcn train`, `hogcn eval` and `hogcn probe`: the learned methods and their comparison."""

import argparse
from pathlib import Path


def register(sub) -> None:
    t = sub.add_parser("train", help="train one method on a dataset folder")
    t.add_argument(
        "--model", required=True, help="hogcn, hogcn-nodesc, basegcn, hogcn-onehot, cte, cahmp"
    )
    t.add_argument(
        "--data", type=Path, required=True, help="dataset folder (synthetic or imported)"
    )
    t.add_argument("--out", type=Path, required=True, help="checkpoint to write (.pt)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto")
    t.add_argument("--init", type=Path, help="start from this checkpoint (fine-tuning)")
    t.add_argument(
        "--lr",
        type=float,
        default=1e-3,
        help="Adam's learning rate (the paper's 1e-3; lower to fine-tune)",
    )
    t.add_argument(
        "--split", choices=["take", "window"], default="take",
        help="validation split by take (default) or by window (few takes: a lab's own)",
    )  # fmt: skip
    t.add_argument(
        "--set", action="append", default=[], metavar="FIELD=VALUE", dest="model_set",
        help="a model configuration field, e.g. fusion_channels=32 (repeatable; default: the "
        "method's own)",
    )  # fmt: skip
    t.add_argument("--max-epochs", type=int, default=40)
    t.add_argument("--patience", type=int, default=4)
    t.add_argument(
        "--lr-drop", type=float, default=0.3, metavar="F",
        help="at the first early stop, go back to the best epoch and go on at F × the learning "
        "rate until the next (default 0.3; 0: end at the first)",
    )  # fmt: skip
    t.add_argument(
        "--human-noise", type=float, default=0.0, metavar="M",
        help="Gaussian noise (m) added to each observed joint in training batches (default 0)",
    )  # fmt: skip
    t.add_argument(
        "--carry-person", type=float, default=0.0, metavar="P",
        help="share of training windows whose observed person is their frame-K pose carried "
        "along the object's path, skipped by the human loss (default 0)",
    )  # fmt: skip
    t.add_argument(
        "--hold-out", default="", metavar="CATEGORY",
        help="keep this category's windows out of training and validation, for `hogcn eval "
        "--hold-out` (default: none)",
    )  # fmt: skip
    t.add_argument(
        "--precision", choices=["fp32", "bf16"], default="fp32",
        help="the training forward pass in fp32 or under bf16 autocast (default fp32; "
        "checkpoints, validation and serving are fp32 either way)",
    )  # fmt: skip
    t.add_argument("--max-minutes", type=float, default=60.0)
    t.add_argument("--json", action="store_true", help="print one JSON document")
    t.set_defaults(run=train)

    e = sub.add_parser("eval", help="every method: tables like the paper's II and III, plots")
    e.add_argument(
        "--checkpoints",
        type=Path,
        default=Path(__file__).resolve().parents[1] / "model" / "checkpoints",
    )
    e.add_argument("--data", type=Path, required=True, help="dataset folder")
    e.add_argument(
        "--out", type=Path, required=True, help="folder for results.md, results.json, plots"
    )
    e.add_argument(
        "--real", type=Path, nargs="*", default=None, help="released .data takes (default: shared/)"
    )
    e.add_argument(
        "--human-only",
        type=Path,
        nargs="*",
        default=None,
        help="BVH takes without object (default: the CMU capture in shared/)",
    )
    e.add_argument(
        "--hold-out", default=None, metavar="CATEGORY",
        help="instead: every method on this category's windows, with checkpoints trained by "
        "`hogcn train --hold-out CATEGORY` (model.evaluate.evaluate_hold_out)",
    )  # fmt: skip
    e.add_argument("--json", action="store_true", help="print one JSON document")
    e.set_defaults(run=evaluate)

    pr = sub.add_parser(
        "probe", help="what in a real take drives a method's object prediction (model.probe)"
    )
    pr.add_argument("--method", default="hogcn")
    pr.add_argument("--checkpoint", type=Path, default=None, help="default: the bundled one")
    pr.add_argument(
        "--real", type=Path, nargs="*", default=None, help="released .data takes (default: shared/)"
    )
    pr.add_argument(
        "--transplant", type=Path, default=None, metavar="DATA",
        help="also swap the people between the real take's steady windows and this synthetic "
        "dataset's (model.probe.transplant)",
    )  # fmt: skip
    pr.add_argument(
        "--neighbours", type=Path, default=None, metavar="DATA",
        help="also find the synthetic windows of this dataset that the method takes each real "
        "window for, in its object head's features (model.probe.neighbours)",
    )  # fmt: skip
    pr.add_argument(
        "--kinematics", type=Path, default=None, metavar="DATA",
        help="also say how far this synthetic dataset's objects go that move as the real one "
        "does at frame K, with no model (model.probe.kinematic_matches)",
    )  # fmt: skip
    pr.add_argument(
        "--still-object", type=Path, default=None, metavar="DATA",
        help="also predict this synthetic dataset's test windows whose object moves, with the "
        "object's observed keypoints held still (model.probe.still_object)",
    )  # fmt: skip
    pr.add_argument(
        "--held-out", type=Path, default=None, metavar="DATA",
        help="also say how far the category the checkpoint was trained without (`hogcn train "
        "--hold-out`) lies from its training windows of this dataset in the object head's "
        "features, and what it predicts for that category's still objects "
        "(model.probe.category_distance)",
    )  # fmt: skip
    pr.add_argument(
        "--windows", action="store_true",
        help="also give every window of the take: the object's travel, its direction and the "
        "error at 1 s, beside constant velocity (model.probe.window_by_window)",
    )  # fmt: skip
    pr.add_argument("--json", action="store_true", help="print one JSON document")
    pr.set_defaults(run=probe)


def train(args: argparse.Namespace) -> int:
    from hogcn.cli import emit
    from model.methods import parse_method
    from model.train import TrainConfig
    from model.train import train as run

    config = TrainConfig(seed=args.seed, device=args.device, max_epochs=args.max_epochs, patience=args.patience,
                         max_minutes=args.max_minutes, lr=args.lr, split=args.split,
                         lr_drop=args.lr_drop, human_noise=args.human_noise,
                         carry_person=args.carry_person, hold_out=args.hold_out,
                         precision=args.precision)  # fmt: skip
    result = run(
        parse_method(args.model),
        args.data,
        args.out,
        config,
        init=args.init,
        model_config=_model_settings(args.model_set),
        progress=not args.json,
    )
    emit(result, as_json=args.json,
         text=f"{result['method']}: best epoch {result['best_epoch']} of {result['epochs']} "
         f"(val loss {result['best_val_loss']:.4f}, {result['stopped']}) in {result['seconds']:.0f} s "
         f"→ {result['checkpoint']}")  # fmt: skip
    return 0


def _model_settings(pairs: list[str]) -> dict | None:
    """`--set FIELD=VALUE` pairs → a model configuration dict (numbers and true/false where
    they parse)."""
    from hogcn.cli import UsageError

    if not pairs:
        return None
    out = {}
    for pair in pairs:
        field, sep, value = pair.partition("=")
        if not sep or not field:
            raise UsageError(f"--set expects FIELD=VALUE, got {pair!r}")
        out[field] = _value(value)
    return out


def _value(value: str) -> bool | int | float | str:
    if value.lower() in ("true", "false"):
        return value.lower() == "true"
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return value


def evaluate(args: argparse.Namespace) -> int:
    from hogcn.cli import UsageError, emit
    from hogcn.cmd_data import _default_real
    from model.evaluate import evaluate as run
    from model.evaluate import evaluate_hold_out

    if args.hold_out is not None:
        real_takes = {"--real": args.real, "--human-only": args.human_only}
        given = [" ".join([flag, *map(str, v)]) for flag, v in real_takes.items() if v is not None]
        if given:
            raise UsageError(
                f"--hold-out {args.hold_out} evaluates synthetic windows only; it takes no "
                f"{' or '.join(given)} (run `hogcn eval` without --hold-out for real takes)"
            )
        doc = evaluate_hold_out(args.checkpoints, args.data, args.out, args.hold_out)
        emit(doc, as_json=args.json, text=Path(doc["markdown"]).read_text())
        return 0
    real = args.real if args.real is not None else _default_real()
    human_only = args.human_only if args.human_only is not None else _default_real("*.bvh")
    doc = run(args.checkpoints, args.data, args.out, real=real, human_only=human_only)
    emit(doc, as_json=args.json, text=Path(doc["markdown"]).read_text())
    return 0


def probe(args: argparse.Namespace) -> int:
    import numpy as np

    from capture.importers.paper import import_paper
    from capture.windows import Split, load_windows, split_windows, take_windows
    from hogcn.cli import UsageError, emit
    from hogcn.cmd_data import _default_real
    from model import Predictor
    from model.probe import (
        check_features,
        kinematic_matches,
        kinematics_table,
        neighbours,
        neighbours_table,
        still_object,
        still_object_table,
        table,
        transplant,
        transplant_table,
        window_by_window,
        window_by_window_table,
    )
    from model.probe import probe as run

    files = args.real if args.real is not None else _default_real()
    if not files:
        raise UsageError("no released take given (--real) or found in shared/data/real")
    predictor = Predictor.load(args.method, checkpoint=args.checkpoint)
    for flag, value in (("--neighbours", args.neighbours), ("--held-out", args.held_out)):
        if value is not None:  # before any work, not after the plain probe
            try:
                check_features(predictor)
            except ValueError as e:
                raise UsageError(f"{flag}: {e}") from None
    if args.held_out is not None and not predictor.info["hold_out"]:
        raise UsageError(
            f"--held-out: checkpoint {predictor.info['checkpoint']} was trained on every "
            "category; give one trained with `hogcn train --hold-out CATEGORY`"
        )
    synthetic = load_windows(args.transplant) if args.transplant is not None else None
    nearest = load_windows(args.neighbours) if args.neighbours is not None else None
    moving = load_windows(args.kinematics) if args.kinematics is not None else None
    doc, texts = {"method": predictor.method.value, "takes": {}}, []
    for f in files:
        for i, take in enumerate(import_paper(f)):
            w = take_windows(take)
            objects = [take.meta.object] * len(w["human"])
            r = run(predictor, w, objects)
            name = f"{Path(f).name}#{i}"
            doc["takes"][name] = {"windows": r["windows"], "true_mm": r["true_mm"].round(1).tolist(),
                                  "predicted_mm": {k: v.round(1).tolist() for k, v in r["predicted_mm"].items()},
                                  "still_object_mm": r["still_object_mm"].round(1).tolist()}  # fmt: skip
            texts.append(f"{name}\n{table(r, doc['method'])}")
            if args.windows:
                ww = window_by_window(predictor, w, objects)
                doc["takes"][name]["window_by_window"] = {
                    k: [None if np.isnan(x) else round(float(x), 1) for x in v]
                    for k, v in ww.items()
                }
                texts.append(window_by_window_table(ww, doc["method"]))
            if synthetic is not None:
                t = transplant(predictor, w, take.meta.object, synthetic)
                doc["takes"][name]["transplant"] = t
                texts.append(transplant_table(t, doc["method"], r["true_mm"].mean()))
            if nearest is not None:
                try:
                    n = neighbours(predictor, w, take.meta.object, nearest)
                except ValueError as e:
                    raise UsageError(f"--neighbours: {e}") from None
                doc["takes"][name]["neighbours"] = n
                texts.append(neighbours_table(n, doc["method"]))
            if moving is not None:
                try:
                    km = kinematic_matches(w, take.meta.object, moving)
                except ValueError as e:
                    raise UsageError(f"--kinematics: {e}") from None
                doc["takes"][name]["kinematics"] = km
                texts.append(kinematics_table(km))
    if args.still_object is not None:
        held = load_windows(args.still_object)
        try:
            still = still_object(predictor, held, np.flatnonzero(split_windows(held) == Split.TEST))
        except ValueError as e:
            raise UsageError(f"--still-object: {args.still_object}'s test split: {e}") from None
        doc["still_object"] = still
        texts.append(still_object_table(still, doc["method"]))
    if args.held_out is not None:
        texts.append(_held_out(predictor, args.held_out, doc))
    emit(doc, as_json=args.json, text="\n\n".join(texts))
    return 0


def _held_out(predictor, data: Path, doc: dict) -> str:
    """`hogcn probe --held-out DATA`: `model.probe.category_distance` against the checkpoint's own
    training windows of DATA (the split it was trained with, less its held-out category)."""
    import numpy as np

    from capture.windows import Split, SplitMode, load_windows, split_windows
    from hogcn.cli import UsageError
    from model.probe import category_distance, category_distance_table
    from model.train import data_hash

    info = predictor.info
    w = load_windows(data)  # refuses a folder that is not a dataset
    digest = data_hash(data)
    if digest != info["data_hash"]:
        raise UsageError(
            f"--held-out: {data} is not the dataset checkpoint {info['checkpoint']} was trained "
            f"on (data hash {digest}, the checkpoint's {info['data_hash']})"
        )
    splits = split_windows(w, SplitMode(info["split"]))
    held = w.categories == info["hold_out"]
    reference = np.flatnonzero((splits == Split.TRAIN) & ~held)
    seen = np.flatnonzero((splits == Split.TEST) & ~held)
    try:
        r = category_distance(predictor, w, info["hold_out"], reference, seen)
    except ValueError as e:
        raise UsageError(f"--held-out: {e}") from None
    doc["held_out"] = r
    return category_distance_table(r, doc["method"])
