"""What in a take drives a method's object prediction (`hogcn probe`): the object's predicted
travel over the next second, window by window, with the observed person replaced in turn.

Every probe keeps the object's observed keypoints and changes only the person's 10 observed
frames (frame K is the last):

    observed     as captured
    carried      the frame-K pose carried along the object's path (no walking, no sway)
    frozen       the frame-K pose held still
    hip-locked   the hip moved along the object's path, the body's motion about the hip kept
    rigid-legs   thighs, shins, feet and toes moving rigidly with the hip, the rest as captured
    rigid-upper  trunk, head and arms moving rigidly with the hip, the rest as captured

and, the other way round, `still object`: the person as captured and the object's keypoints
held at their frame-K pose, which tells how much of the prediction comes from the object's own
observed motion (constant velocity: all of it; a method that reads the person alone: none).

On the paper's released take this shows that the learned methods read the real person's
walking body as "about to stop" (README, "Results").

`transplant` asks the same question the other way round, with synthetic windows: it pairs
each steady real window with each synthetic window whose object (same category) moves as
steadily, fits the synthetic object onto the real one at frame K, and swaps the people
between them, so that the real person pushes a synthetic object's motion and a synthetic
person the real one's.

`neighbours` asks what the method takes each real window for: the synthetic windows nearest
to it in what the object head reads, with their motion and travel.

`category_distance` asks the same of a category the method was never trained on
(`hogcn train --hold-out`): how far its windows lie from every training window in what the
object head reads, against how far the other categories' test windows lie, and how far the
method moves the category's objects that stay still.

`still_object` holds the object still in synthetic windows: how much a method's object
prediction loses when the object's observed motion is taken from it (its keypoints held at
frame K).

`window_by_window` gives every window of the take as the method predicts it beside constant
velocity: the object's travel, its direction and its error at 1 s.

`kinematic_matches` asks the data, with no method: how far the synthetic objects go that move
as the real one does at frame K (what any method reading only the object's motion would learn
to predict from that data).
"""

import numpy as np

from capture.geometry import kabsch, kabsch_residual
from capture.objects import instance_model, resolve_category
from capture.skeleton import HIP, JOINT
from capture.windows import OBSERVED, SAMPLE_S, K, Windows
from model.metrics import prediction_errors

PROBES = ("observed", "carried", "frozen", "hip-locked", "rigid-legs", "rigid-upper")
LEGS = tuple(JOINT[f"{s}{j}"] for s in "LR" for j in ("Thigh", "Shin", "Foot", "Toe"))
ARMS = tuple(f"{s}{j}" for s in "LR" for j in ("Shoulder", "UArm", "FArm", "Hand"))
UPPER = tuple(JOINT[n] for n in ("Ab", "Chest", "Neck", "Head", *ARMS))
STEADY_MPS = 0.3  # windows whose object moves at least this fast at frame K
TRANSPLANT_MAX_MPS = 0.6  # synthetic partners no faster than this at frame K
STILL_MM = 10  # an object that travels less than this over the next second stays still


def held_still(x: np.ndarray) -> np.ndarray:
    """Frames (N, T, P, 3), observed or whole windows → the frame-K pose held over the
    observed frames (N, 10, P, 3)."""
    return np.repeat(x[:, K : K + 1], OBSERVED, 1)


def probed_humans(human: np.ndarray, keypoints: np.ndarray) -> dict[str, np.ndarray]:
    """human (N, 10, 21, 3), keypoints (N, 10, 12, 3), observed frames → {probe: human}."""
    pose_K, hip = human[:, K : K + 1], human[:, :, HIP : HIP + 1]
    along = (keypoints.mean(2) - keypoints[:, K].mean(1)[:, None])[:, :, None]  # object's path
    about_hip = hip - hip[:, K : K + 1]

    def rigid(joints: tuple[int, ...]) -> np.ndarray:
        out = human.copy()
        out[:, :, joints] = pose_K[:, :, joints] + about_hip
        return out

    return {
        "observed": human,
        "carried": pose_K + along,
        "frozen": held_still(human),
        "hip-locked": human - about_hip + along,
        "rigid-legs": rigid(LEGS),
        "rigid-upper": rigid(UPPER),
    }


def _speed_at_k(keypoints: np.ndarray) -> np.ndarray:
    centre = keypoints.mean(2)
    return np.linalg.norm(centre[:, K] - centre[:, K - 1], axis=-1) / SAMPLE_S


def _true_displacement(keypoints: np.ndarray) -> np.ndarray:
    """The object centre's true displacement from frame K to the last future frame (m) in whole
    windows (N, 20, 12, 3): (N, 3)."""
    centre = keypoints.mean(2)
    return centre[:, -1] - centre[:, K]


def _true_travel_mm(keypoints: np.ndarray) -> np.ndarray:
    """How far the object's centre truly moves from frame K to the last future frame (mm) in
    whole windows (N, 20, 12, 3)."""
    return 1000 * np.linalg.norm(_true_displacement(keypoints), axis=-1)


def travel_mm(predictor, human, keypoints, objects) -> np.ndarray:
    """How far (mm) the method predicts the object's centre moves over the next second (N,)."""
    return _predicted_travel_mm(predictor.predict(human, keypoints, objects), keypoints)


def _predicted_displacement(prediction, keypoints: np.ndarray) -> np.ndarray:
    """A prediction's object centre at the last future frame less the centre at frame K of
    `keypoints` (observed frames, or whole windows): (N, 3) m."""
    return prediction.object_keypoints[:, -1].mean(1) - keypoints[:, K].mean(1)


def _predicted_travel_mm(prediction, keypoints: np.ndarray) -> np.ndarray:
    """How far a prediction moves the object's centre over the next second: (N,) mm."""
    return 1000 * np.linalg.norm(_predicted_displacement(prediction, keypoints), axis=-1)


def probe(predictor, windows: dict[str, np.ndarray], objects: list[str]) -> dict:
    """`windows` as `capture.windows.take_windows` gives them (20 frames). Only the windows in
    which the object moves steadily at frame K are probed (`STEADY_MPS`); returns their indices,
    the true travel and each probe's predicted travel (mm)."""
    human, kp = windows["human"], windows["keypoints"]
    idx = np.flatnonzero(_speed_at_k(kp) >= STEADY_MPS)
    objects = [objects[i] for i in idx]
    h, k = human[idx, :OBSERVED], kp[idx, :OBSERVED]
    true = _true_travel_mm(kp[idx])
    predicted = {
        name: travel_mm(predictor, hp, k, objects) for name, hp in probed_humans(h, k).items()
    }
    still = travel_mm(predictor, h, held_still(k), objects)
    return {"windows": idx.tolist(), "true_mm": true, "predicted_mm": predicted,
            "still_object_mm": still}  # fmt: skip


MIN_TRAVEL_MM = 10.0  # a direction is given only for travel at least this long


def window_by_window(predictor, windows: dict[str, np.ndarray], objects: list[str]) -> dict:
    """Every window of a take (`capture.windows.take_windows`, 20 frames): the object's speed
    at frame K (m/s), its true and predicted travel over the next second (mm), the angle between
    the predicted and the true horizontal displacement of its centre (degrees; NaN where either
    is under `MIN_TRAVEL_MM`), and the object's error at 1 s (MPJPE-O at the last future frame,
    mm) of the method and of constant velocity beside it."""
    from model.methods import Method
    from model.predictor import Predictor

    human, kp = windows["human"], windows["keypoints"]
    h, k = human[:, :OBSERVED], kp[:, :OBSERVED]
    true_step = _true_displacement(kp)

    def at_one_second(p) -> np.ndarray:
        return prediction_errors(p, human, kp, windows["delta"])["mpjpe_o_mm"][:, -1]

    p = predictor.predict(h, k, objects)
    step = _predicted_displacement(p, kp)
    true_mm, predicted_mm = (1000 * np.linalg.norm(x, axis=-1) for x in (true_step, step))
    a, b = step[:, :2], true_step[:, :2]
    norms = np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
    cos = (a * b).sum(-1) / np.where(norms > 0, norms, 1.0)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    angle[np.minimum(true_mm, predicted_mm) < MIN_TRAVEL_MM] = np.nan
    baseline = Predictor.load(Method.CONSTANT_VELOCITY).predict(h, k, objects)
    return {"speed_mps": _speed_at_k(kp), "true_mm": true_mm, "predicted_mm": predicted_mm,
            "angle_deg": angle, "error_1s_mm": at_one_second(p),
            "constant_velocity_1s_mm": at_one_second(baseline)}  # fmt: skip


def window_by_window_table(result: dict, method: str) -> str:
    """`window_by_window` as plain text."""
    rows = [f"{method}, window by window: the object's speed at frame K (m/s), its travel over the "
            "next second, true and predicted (mm), the predicted direction against the true one "
            "(degrees), and the error at 1 s (mm) of the method and of constant velocity",
            f"{'window':>6} {'speed':>6} {'true':>6} {'pred':>6} {'angle':>6} {'error':>7} "
            f"{'const.v':>7}"]  # fmt: skip
    for i in range(len(result["true_mm"])):
        angle = result["angle_deg"][i]
        rows.append(f"{i:>6} {result['speed_mps'][i]:6.2f} {result['true_mm'][i]:6.0f} "
                    f"{result['predicted_mm'][i]:6.0f} {'-' if np.isnan(angle) else f'{angle:.0f}':>6} "
                    f"{result['error_1s_mm'][i]:7.0f} {result['constant_velocity_1s_mm'][i]:7.0f}")  # fmt: skip
    return "\n".join(rows)


def still_object(predictor, synthetic: Windows, which: np.ndarray | None = None) -> dict:
    """The synthetic windows (of `which`, indices; default all) whose object moves at least
    `STEADY_MPS` at frame K, predicted as observed and with the object's keypoints held at their
    frame-K pose (the person as observed): the true and predicted travel over the next second
    and MPJPE-O over its 10 frames (mm; mean over windows). What the prediction loses with the
    object held still is what it reads from the object's own motion."""
    which = np.arange(len(synthetic)) if which is None else np.asarray(which)
    moving = which[_speed_at_k(synthetic.keypoints[which]) >= STEADY_MPS]
    if not len(moving):
        raise ValueError(
            f"no window here has its object moving at {STEADY_MPS} m/s or more at frame K"
        )
    human, kp = synthetic.human[moving], synthetic.keypoints[moving]
    objects = [synthetic.objects[i] for i in moving]
    inputs = {
        "observed": kp[:, :OBSERVED],
        "still_object": held_still(kp),
    }
    out = {"windows": len(moving), "true_mm": float(_true_travel_mm(kp).mean())}
    for name, k in inputs.items():
        p = predictor.predict(human[:, :OBSERVED], k, objects)
        error = prediction_errors(p, human, kp, synthetic.delta[moving])["mpjpe_o_mm"]
        out[name] = {"predicted_mm": float(_predicted_travel_mm(p, kp).mean()),
                     "mpjpe_o_mm": float(error.mean())}  # fmt: skip
    return out


def still_object_table(result: dict, method: str) -> str:
    """`still_object` as plain text."""
    rows = [f"{method}: {result['windows']} synthetic windows whose object moves at {STEADY_MPS} m/s "
            f"or more at frame K (true travel over the next second {result['true_mm']:.0f} mm)",
            f"{'object':<14} {'travel (mm)':>12} {'MPJPE-O (mm)':>13}"]  # fmt: skip
    for name in ("observed", "still_object"):
        r = result[name]
        label = name.replace("_", " ")
        rows.append(f"{label:<14} {r['predicted_mm']:12.0f} {r['mpjpe_o_mm']:13.1f}")
    return "\n".join(rows)


def table(result: dict, method: str) -> str:
    """The probe as plain text: one row per window, one column per probe."""
    columns = [result["predicted_mm"][p] for p in PROBES] + [result["still_object_mm"]]
    names = (*PROBES, "still object")
    head = f"{'window':>6}  {'true':>6}  " + "  ".join(f"{p:>12}" for p in names)
    rows = [f"{method}: object travel over the next second (mm), per probe (the person "
            "replaced; last, the object held still)", head]  # fmt: skip
    for i, w in enumerate(result["windows"]):
        cells = "  ".join(f"{c[i]:12.0f}" for c in columns)
        rows.append(f"{w:>6}  {result['true_mm'][i]:6.0f}  {cells}")
    means = "  ".join(f"{c.mean():12.0f}" for c in columns)
    rows.append(f"{'mean':>6}  {result['true_mm'].mean():6.0f}  {means}")
    return "\n".join(rows)


PAIRINGS = ("real object, real person", "real object, synthetic person",
            "synthetic object, real person", "synthetic object, synthetic person")  # fmt: skip
# The real person on the real object with one part from the synthetic person: the pelvis's
# path, or the legs or the upper body as they move about the pelvis (placed on the real one).
PARTS = ("real person, synthetic hip path", "real person, synthetic legs about the hip",
         "real person, synthetic upper body about the hip")  # fmt: skip


def _relabellings(instance: str) -> list[np.ndarray]:
    """Orders of the instance's keypoints that describe the same shape: itself, and the order
    after a half turn about the vertical where that maps the keypoints onto themselves (a
    table or box pushed from its front looks like one pushed from its back)."""
    kp = instance_model(instance).keypoints
    turned = kp * np.array([-1.0, -1.0, 1.0])
    d = np.linalg.norm(kp[None] - turned[:, None], axis=-1)  # (turned, original)
    order = d.argmin(1)
    same = len(set(order)) == len(kp) and d.min(1).max() < 0.01
    return [np.arange(len(kp))] + ([order] if same else [])


def transplanted(windows: dict[str, np.ndarray], instance: str, synthetic: Windows,
                 max_pairs: int = 4000) -> tuple[dict, dict]:  # fmt: skip
    """The observed people and objects of `transplant`'s pairs, combined each way (`PAIRINGS`)
    and part by part (`PARTS`): ({name: (human (P, 10, 21, 3), keypoints (P, 10, 12, 3))},
    counts)."""
    real_h, real_k = windows["human"][:, :OBSERVED], windows["keypoints"][:, :OBSERVED]
    real_i = np.flatnonzero(_speed_at_k(real_k) >= STEADY_MPS)
    category = resolve_category(instance)
    same = synthetic.categories == category.value
    speed = _speed_at_k(synthetic.keypoints[:, :OBSERVED])
    syn_i = np.flatnonzero(same & (speed >= STEADY_MPS) & (speed <= TRANSPLANT_MAX_MPS))
    if not len(real_i) or not len(syn_i):
        raise ValueError(
            f"transplant needs steady windows on both sides: {len(real_i)} real, {len(syn_i)} "
            f"synthetic of category {category} moving at {STEADY_MPS}–{TRANSPLANT_MAX_MPS} m/s "
            "at frame K"
        )
    pairs = np.array([(a, b) for a in real_i for b in syn_i])
    pairs = pairs[np.linspace(0, len(pairs) - 1, min(len(pairs), max_pairs)).astype(int)]
    a, b = pairs[:, 0], pairs[:, 1]
    syn_h = synthetic.human[b, :OBSERVED].astype(np.float64)
    syn_k = synthetic.keypoints[b, :OBSERVED].astype(np.float64)
    rk = real_k[a].astype(np.float64)
    # The real keypoints in the labelling that fits the synthetic ones best at frame K.
    labels = _relabellings(instance)
    residual = [kabsch_residual(syn_k[:, K], rk[:, K][:, o]).mean(-1) for o in labels]
    best = np.argmin(np.stack(residual), 0)
    rk = np.stack([rk[i][:, labels[j]] for i, j in enumerate(best)])
    R, t = kabsch(syn_k[:, K], rk[:, K])  # synthetic → real, per pair

    def to_real(x):
        return np.einsum("nij,ntvj->ntvi", R, x) + t[:, None, None]

    def to_synthetic(x):
        return np.einsum("nji,ntvj->ntvi", R, x - t[:, None, None])

    rh, sh = real_h[a].astype(np.float64), to_real(syn_h)
    combos = {
        PAIRINGS[0]: (rh, rk),
        PAIRINGS[1]: (sh, rk),
        PAIRINGS[2]: (to_synthetic(rh), syn_k),
        PAIRINGS[3]: (syn_h, syn_k),
    }
    r_hip, s_hip = rh[:, :, HIP : HIP + 1], sh[:, :, HIP : HIP + 1]
    hip_path = rh + (s_hip - s_hip[:, K : K + 1]) - (r_hip - r_hip[:, K : K + 1])
    combos[PARTS[0]] = (hip_path, rk)
    for name, joints in ((PARTS[1], LEGS), (PARTS[2], UPPER)):
        h = rh.copy()
        h[:, :, joints] = r_hip + (sh - s_hip)[:, :, joints]
        combos[name] = (h, rk)
    counts = {
        "real_windows": len(real_i),
        "synthetic_windows": len(syn_i),
        "pairs": len(pairs),
        "synthetic_true_mm": float(_true_travel_mm(synthetic.keypoints[syn_i]).mean()),
    }
    return combos, counts


def transplant(predictor, windows: dict[str, np.ndarray], instance: str, synthetic: Windows,
               max_pairs: int = 4000) -> dict:  # fmt: skip
    """The predicted travel over the next second (mm, mean over pairs) with the real and the
    synthetic people and objects combined each way (`PAIRINGS`), and with parts of the real
    person replaced by the synthetic one's (`PARTS`). `windows` as
    `capture.windows.take_windows` gives them, of the object `instance`; `synthetic`: windows
    of a synthetic dataset, of which those of the same category moving at `STEADY_MPS` to
    `TRANSPLANT_MAX_MPS` at frame K are used (at most `max_pairs` pairs, evenly spaced)."""
    combos, counts = transplanted(windows, instance, synthetic, max_pairs)
    objects = [instance] * counts["pairs"]
    travel = {
        name: float(
            travel_mm(predictor, h.astype(np.float32), k.astype(np.float32), objects).mean()
        )
        for name, (h, k) in combos.items()
    }
    return {**counts, "predicted_mm": travel}


def transplant_table(result: dict, method: str, true_mm: float) -> str:
    """`transplant`'s result as plain text, beside the real windows' true travel."""
    rows = [
        f"{method}: object travel over the next second (mm), people and objects swapped "
        f"({result['real_windows']} real × {result['synthetic_windows']} synthetic windows, "
        f"{result['pairs']} pairs; the real object travels {true_mm:.0f}, the synthetic ones "
        f"{result['synthetic_true_mm']:.0f})"
    ]
    width = max(map(len, result["predicted_mm"]))
    rows += [f"  {name:<{width}} {mm:6.0f}" for name, mm in result["predicted_mm"].items()]
    return "\n".join(rows)


NEIGHBOURS = 30  # synthetic windows nearest to each real one
TREND_S = 0.3  # the object's speed change over this long before frame K
TREND_MPS = 0.05  # … beyond this is speeding up or slowing down


def check_features(predictor) -> None:
    """Refuse, naming the method, a predictor whose features `features` cannot read."""
    if predictor.model is None:
        raise ValueError(
            f"method {predictor.method.value!r} has no object head to read features from; "
            "features work for the learned methods"
        )


def _head(model):
    """The module whose input, on its first call of a forward pass, is what the object head
    reads: the HO-GCN variants' and CAHMP's object head (CAHMP calls it once a future frame;
    the first call reads the object node's state after the 10 observed frames), C-TE's decoder
    (its bottleneck, which the human's joints are decoded from too)."""
    return model.object_head if hasattr(model, "object_head") else model.decoder


def features(predictor, human: np.ndarray, keypoints: np.ndarray, objects) -> np.ndarray:
    """What a learned method's object head reads for each window (`_head`): for the HO-GCN
    variants the ST-fusion features and the weighted descriptor (or keypoints), concatenated:
    (N, F). Observed frames, world frame."""
    import torch

    from model.prepare import category_indices, observed_inputs

    check_features(predictor)
    model = predictor.model
    h, k, _ = observed_inputs(human[:, :OBSERVED], keypoints[:, :OBSERVED])
    category = torch.from_numpy(category_indices(objects))
    out: list[torch.Tensor] = []
    calls: list[torch.Tensor] = []
    hook = _head(model).register_forward_hook(lambda m, inputs, y: calls.append(inputs[0]))
    try:
        model.eval()
        with torch.no_grad():
            for s in range(0, len(h), 512):
                calls.clear()
                model(h[s : s + 512], k[s : s + 512], None, category[s : s + 512])
                out.append(calls[0])
    finally:
        hook.remove()
    return torch.cat(out).numpy()


def _trend(keypoints: np.ndarray) -> np.ndarray:
    """The object's speed at frame K less its speed TREND_S earlier (m/s)."""
    centre = keypoints.mean(2)
    back = round(TREND_S / SAMPLE_S)
    earlier = np.linalg.norm(centre[:, K - back] - centre[:, K - back - 1], axis=-1) / SAMPLE_S
    return _speed_at_k(keypoints) - earlier


def neighbours(predictor, windows: dict[str, np.ndarray], instance: str, synthetic: Windows,
               k: int = NEIGHBOURS, reference: int = 500) -> dict:  # fmt: skip
    """Which synthetic windows the method takes each real window for: the `k` nearest in its
    object head's features (`features`, standardised over the synthetic windows).

    Per real window: how far its nearest synthetic window is, as a multiple of how far a
    synthetic window's nearest window of another take is (the median over `reference` of them,
    evenly spaced: a sim-to-real gap in the model's own terms); the real object's speed and
    trend at frame K; and the neighbours' mean speed, trend, true and predicted travel over
    the next second, and their shares slowing down and speeding up (`TREND_MPS`)."""
    import torch

    real_h, real_k = windows["human"], windows["keypoints"]
    syn_f = features(predictor, synthetic.human, synthetic.keypoints, list(synthetic.objects))
    real_f = features(predictor, real_h, real_k, [instance] * len(real_h))
    mean, scale = syn_f.mean(0), syn_f.std(0) + 1e-6
    syn_t = torch.from_numpy((syn_f - mean) / scale)
    real_t = torch.from_numpy((real_f - mean) / scale)

    ref = np.linspace(0, len(syn_f) - 1, min(reference, len(syn_f))).astype(int)
    d_ref = torch.cdist(syn_t[ref], syn_t).numpy()
    d_ref[synthetic.take[ref][:, None] == synthetic.take[None, :]] = np.inf  # other takes only
    typical = float(np.median(d_ref.min(1)))

    d = torch.cdist(real_t, syn_t).numpy()
    nearest = np.argsort(d, 1)[:, :k]
    syn_speed, syn_trend = _speed_at_k(synthetic.keypoints), _trend(synthetic.keypoints)
    syn_true = _true_travel_mm(synthetic.keypoints)
    syn_pred = travel_mm(predictor, synthetic.human[:, :OBSERVED],
                         synthetic.keypoints[:, :OBSERVED], list(synthetic.objects))  # fmt: skip
    objects = [instance] * len(real_h)
    real = {
        "speed_mps": _speed_at_k(real_k),
        "trend_mps": _trend(real_k),
        "true_mm": _true_travel_mm(real_k),
        "predicted_mm": travel_mm(predictor, real_h[:, :OBSERVED], real_k[:, :OBSERVED], objects),
    }
    rows = []
    for i, nn in enumerate(nearest):
        rows.append({
            "distance": float(d[i, nn[0]] / typical),
            **{name: float(v[i]) for name, v in real.items()},
            "neighbours": {
                "speed_mps": float(syn_speed[nn].mean()),
                "trend_mps": float(syn_trend[nn].mean()),
                "slowing": float((syn_trend[nn] < -TREND_MPS).mean()),
                "speeding_up": float((syn_trend[nn] > TREND_MPS).mean()),
                "true_mm": float(syn_true[nn].mean()),
                "predicted_mm": float(syn_pred[nn].mean()),
                "push_forward": float((synthetic.actions[nn] == "push_forward").mean()),
            },
        })  # fmt: skip
    return {"k": k, "typical_distance": typical, "synthetic_windows": len(syn_f), "windows": rows}


def neighbours_table(result: dict, method: str) -> str:
    """`neighbours` as plain text: one row per real window."""
    head = (f"{'window':>6} {'dist':>5} {'speed':>6} {'trend':>6} {'true':>5} {'pred':>5}  │"
            f" {'speed':>6} {'trend':>6} {'slow':>5} {'faster':>6} {'true':>5} {'pred':>5}")  # fmt: skip
    rows = [
        f"{method}: each real window's {result['k']} nearest of {result['synthetic_windows']} "
        "synthetic windows in the object head's features (dist: to the nearest, × a synthetic "
        "window's to its nearest of another take; speed, trend in m/s at frame K; true, pred: "
        "travel over the next second in mm; slow, faster: shares of neighbours slowing down or "
        "speeding up)",
        f"{'real window':>44}  │ {'its synthetic neighbours':>24}",
        head,
    ]
    for i, r in enumerate(result["windows"]):
        n = r["neighbours"]
        rows.append(
            f"{i:>6} {r['distance']:5.1f} {r['speed_mps']:6.2f} {r['trend_mps']:+6.2f} "
            f"{r['true_mm']:5.0f} {r['predicted_mm']:5.0f}  │ {n['speed_mps']:6.2f} "
            f"{n['trend_mps']:+6.2f} {n['slowing']:5.0%} {n['speeding_up']:6.0%} "
            f"{n['true_mm']:5.0f} {n['predicted_mm']:5.0f}"
        )
    return "\n".join(rows)


def category_distance(predictor, synthetic: Windows, category: str, reference: np.ndarray,
                      seen: np.ndarray) -> dict:  # fmt: skip
    """How new a category is to a method trained without it (`hogcn train --hold-out`), in the
    method's own terms: how far its windows lie from the training windows in what the object
    head reads (`features`, standardised over the training windows), against how far windows
    of the trained categories that it never saw lie; and what it predicts for the objects that
    stay still.

    `reference`: indices of the windows it was trained on; `seen`: indices of windows of the
    trained categories it was not trained on (their test split). Per group, the category's
    windows and the `seen` ones, each at rest at frame K: the median distance of a window to its
    nearest training window, as a multiple of the `seen` group's; and over its windows whose
    object stays still (travels under `STILL_MM` over the next second), the predicted travel
    of the object's centre at each future frame (mm; mean over windows)."""
    import torch

    check_features(predictor)
    category = resolve_category(category).value
    reference, seen = np.asarray(reference), np.asarray(seen)
    if category in set(synthetic.categories[reference]):
        raise ValueError(f"the training windows hold {category!r}: the method has seen it")
    groups = {category: np.flatnonzero((synthetic.categories == category) & synthetic.at_rest),
              "seen": seen[synthetic.at_rest[seen]]}  # fmt: skip
    for name, idx in groups.items():
        if not len(idx):
            raise ValueError(f"no window at rest at frame K in the group {name!r}")

    def feats(w: Windows) -> np.ndarray:
        return features(predictor, w.human, w.keypoints, list(w.objects))

    ref = feats(synthetic.subset(reference))
    mean, scale = ref.mean(0), ref.std(0) + 1e-6
    ref_t = torch.from_numpy((ref - mean) / scale)
    out: dict = {"category": category, "training_windows": len(reference), "groups": {}}
    for name, idx in groups.items():
        w = synthetic.subset(idx)
        q = torch.from_numpy((feats(w) - mean) / scale)
        nearest = torch.cat([torch.cdist(part, ref_t).min(1).values for part in q.split(1024)])
        still = _true_travel_mm(w.keypoints) < STILL_MM
        travel = None
        if still.any():
            p = predictor.predict(w.human[still, :OBSERVED], w.keypoints[still, :OBSERVED],
                                  list(w.objects[still]))  # fmt: skip
            centre = p.object_keypoints.mean(2) - w.keypoints[still, K].mean(1)[:, None]
            travel = (1000 * np.linalg.norm(centre, axis=-1).mean(0)).tolist()
        out["groups"][name] = {
            "windows": len(idx),
            "median_distance": float(nearest.median()),
            "still_windows": int(still.sum()),
            "still_predicted_mm": travel,
        }
    typical = out["groups"]["seen"]["median_distance"]
    for g in out["groups"].values():
        g["distance"] = g["median_distance"] / typical
    return out


def category_distance_table(result: dict, method: str) -> str:
    """`category_distance` as plain text."""
    rows = [f"{method}, trained without {result['category']}: windows at rest at frame K against "
            f"its {result['training_windows']} training windows (dist: median distance to the "
            "nearest in the object head's features, × the trained categories' unseen windows'); "
            f"travel (mm) predicted at 0.1 … 1.0 s for the objects that stay still",
            f"{'group':<10} {'windows':>7} {'dist':>5} {'still':>6}  travel"]  # fmt: skip
    for name, g in result["groups"].items():
        label = result["category"] if name == result["category"] else "trained"
        travel = " ".join(f"{x:4.0f}" for x in g["still_predicted_mm"] or [])
        rows.append(
            f"{label:<10} {g['windows']:>7} {g['distance']:5.1f} {g['still_windows']:>6}  {travel}"
        )
    return "\n".join(rows)


KINEMATIC_SPEED_MPS = 0.05  # matches: within this of the real speed at frame K (and TREND_MPS)
KINEMATIC_MIN = 10  # fewer matches than this give no summary
KEPT_MIN_MPS = 0.1  # whether an object keeps its speed is asked only of one moving this fast


def kinematic_matches(windows: dict[str, np.ndarray], instance: str, synthetic: Windows,
                      speed_tol: float = KINEMATIC_SPEED_MPS,
                      trend_tol: float = TREND_MPS) -> dict:  # fmt: skip
    """What the synthetic data says of each real window from the object's own motion alone, with
    no model and no person: the synthetic windows of the same category whose object moves as
    the real one does at frame K (speed within `speed_tol`, trend within `trend_tol`, m/s), and
    how far they truly go over the next second, against how far the real object goes and how
    far constant velocity would take it. Their mean travel is what a method that reads only the
    object's motion would learn to predict from this data (the conditional mean its loss
    rewards), whatever its architecture.

    Per real window: speed, trend, true travel and constant velocity's (mm); the matches' count,
    mean and 90th-percentile travel, and the share that keeps its speed (travels at least 90 %
    of its own constant-velocity distance; asked where the real object moves at `KEPT_MIN_MPS` or
    more). Counts under `KINEMATIC_MIN` give no summary (None)."""
    category = resolve_category(instance)
    same = synthetic.categories == category.value
    if not same.any():
        raise ValueError(f"no synthetic windows of category {category} to match the real take's")

    def constant_velocity_mm(kp: np.ndarray) -> np.ndarray:
        return 1000 * _speed_at_k(kp) * SAMPLE_S * (kp.shape[1] - OBSERVED)

    syn_k = synthetic.keypoints[same]
    syn_speed, syn_trend, syn_true = _speed_at_k(syn_k), _trend(syn_k), _true_travel_mm(syn_k)
    syn_kept = syn_true >= 0.9 * constant_velocity_mm(syn_k)
    real_k = windows["keypoints"]
    speed, trend = _speed_at_k(real_k), _trend(real_k)
    true, cv = _true_travel_mm(real_k), constant_velocity_mm(real_k)
    rows = []
    for i in range(len(real_k)):
        alike_speed = np.abs(syn_speed - speed[i]) <= speed_tol
        m = alike_speed & (np.abs(syn_trend - trend[i]) <= trend_tol)
        enough = m.sum() >= KINEMATIC_MIN
        rows.append({
            "speed_mps": float(speed[i]), "trend_mps": float(trend[i]),
            "true_mm": float(true[i]), "constant_velocity_mm": float(cv[i]),
            "matches": int(m.sum()),
            "matched_true_mm": float(syn_true[m].mean()) if enough else None,
            "matched_p90_mm": float(np.percentile(syn_true[m], 90)) if enough else None,
            "matched_kept_speed": (
                float(syn_kept[m].mean()) if enough and speed[i] >= KEPT_MIN_MPS else None
            ),
        })  # fmt: skip
    return {"category": str(category), "synthetic_windows": int(same.sum()),
            "speed_tol_mps": speed_tol, "trend_tol_mps": trend_tol, "windows": rows}  # fmt: skip


def kinematics_table(result: dict) -> str:
    """`kinematic_matches` as plain text: one row per real window."""

    def cell(x, spec: str) -> str:
        return format(x, spec) if x is not None else f"{'-':>5}"

    rows = [
        f"each real window against the {result['synthetic_windows']} synthetic {result['category']} "
        f"windows whose object moves as it does at frame K (speed within "
        f"{result['speed_tol_mps']} m/s, trend within {result['trend_tol_mps']}): travel over the "
        "next second in mm (true, constant velocity's; the matches' mean and 90th percentile, and "
        "their share that keeps its speed); no model, no person",
        f"{'window':>6} {'speed':>6} {'trend':>6} {'true':>5} {'c.v.':>5}  │ {'n':>5} {'mean':>5} "
        f"{'p90':>5} {'kept':>5}",
    ]
    for i, r in enumerate(result["windows"]):
        rows.append(
            f"{i:>6} {r['speed_mps']:6.2f} {r['trend_mps']:+6.2f} {r['true_mm']:5.0f} "
            f"{r['constant_velocity_mm']:5.0f}  │ {r['matches']:5d} {cell(r['matched_true_mm'], '5.0f')} "
            f"{cell(r['matched_p90_mm'], '5.0f')} {cell(r['matched_kept_speed'], '5.0%')}"
        )
    return "\n".join(rows)
