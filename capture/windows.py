"""Windows and splits (paper §IV, CONVENTIONS.md "Windows" and "Splits").

A window is 2 s of a take sampled at 10 Hz: 20 frames, 0–9 observed, 10–19 predicted, K = 9.
Windows start every 0.1 s (every 12th frame at 120 Hz); other capture rates are resampled by
linear interpolation in time. The paper keeps a window only if the object is at rest at frame
K (centroid moved < 1 cm and turned < 1° over the last 0.1 s); every window carries that flag,
so reports can add results on all windows.

Shape:
    human      (N, 20, 21, 3)  metres, Z up, world frame
    keypoints  (N, 20, 12, 3)
    delta      (N, 10, 6)      Δ_gt(δ) for δ = 1 … 10 relative to frame K
    moving     (N, 10)         c: 1 where ‖Δt‖ > 5 mm or ‖Δr‖ > 1°
"""

import hashlib
import json
from dataclasses import dataclass, fields
from enum import StrEnum
from pathlib import Path

import numpy as np

from capture import geometry as g
from capture.files import replacing
from capture.objects import resolve_category
from capture.take import CACHE_PREFIX, MANIFEST, Take, load, read_manifest, take_files

WINDOW_S, STEP_S, SAMPLE_S = 2.0, 0.1, 0.1
FRAMES, OBSERVED = 20, 10
K = OBSERVED - 1
REST_TRANSLATION_M, REST_ROTATION_RAD = 0.01, np.radians(1.0)
MOVING_TRANSLATION_M, MOVING_ROTATION_RAD = 0.005, np.radians(1.0)


def moving_label(delta: np.ndarray) -> np.ndarray:
    """c of CONVENTIONS.md for pose changes Δ (..., 6): True where ‖Δt‖ > 5 mm or ‖Δr‖ > 1°."""
    d = np.asarray(delta, dtype=np.float64)
    return (np.linalg.norm(d[..., :3], axis=-1) > MOVING_TRANSLATION_M) | (
        np.linalg.norm(d[..., 3:], axis=-1) > MOVING_ROTATION_RAD
    )


UNSEEN_OBJECTS = ("chair3", "chair4")
# The paper's counts (§IV): windows with the object at rest at frame K.
PAPER_COUNTS = {"seen": 17_872, "unseen": 471, "train": 12_908, "val": 3_227, "test": 1_747}


class Split(StrEnum):
    TRAIN = "train"
    VAL = "val"
    TEST = "test"
    UNSEEN = "unseen"


class SplitMode(StrEnum):
    TAKE = "take"  # no take in two splits (the project's default)
    WINDOW = "window"  # the paper's: windows at random, overlapping windows on both sides


@dataclass(frozen=True)
class Windows:
    """All windows of a dataset, with labels and where each came from."""

    human: np.ndarray  # (N, 20, 21, 3) float32
    keypoints: np.ndarray  # (N, 20, 12, 3) float32
    delta: np.ndarray  # (N, 10, 6) float32
    moving: np.ndarray  # (N, 10) uint8
    at_rest: np.ndarray  # (N,) bool: the paper's protocol keeps these
    take: np.ndarray  # (N,) int32 index into `take_names`
    start_s: np.ndarray  # (N,) float32 start time within the take
    take_names: tuple[str, ...]
    take_objects: tuple[str, ...]
    take_actions: tuple[str, ...]
    take_actors: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.human)

    @property
    def objects(self) -> np.ndarray:
        return np.asarray(self.take_objects)[self.take]

    @property
    def actions(self) -> np.ndarray:
        return np.asarray(self.take_actions)[self.take]

    @property
    def categories(self) -> np.ndarray:
        """Each window's object category (`Category` values), from its take's object."""
        per_take = [resolve_category(o).value for o in self.take_objects]
        return np.asarray(per_take)[self.take]

    def subset(self, index: np.ndarray) -> "Windows":
        per_window = {"human", "keypoints", "delta", "moving", "at_rest", "take", "start_s"}
        return Windows(
            **{
                f.name: getattr(self, f.name)[index]
                if f.name in per_window
                else getattr(self, f.name)
                for f in fields(self)
            }
        )


def _sample(a: np.ndarray, t_frames: np.ndarray) -> np.ndarray:
    """Linear interpolation of a (T, ...) array at fractional frame indices."""
    i0 = np.floor(t_frames).astype(int)
    i1 = np.minimum(i0 + 1, len(a) - 1)
    w = (t_frames - i0).reshape(-1, *([1] * (a.ndim - 1)))
    return (1 - w) * a[i0] + w * a[i1]


def _window_samples(take: Take) -> tuple[np.ndarray, np.ndarray]:
    """Fractional frame indices (N, 20) of every window's samples, and the windows' start frames;
    a window must not touch an invalid frame anywhere between its first and last sample."""
    fps = take.fps
    span = (FRAMES - 1) * SAMPLE_S * fps  # frames between the first and the last sample
    starts = np.arange(0.0, take.num_frames - 1 - span + 1e-9, STEP_S * fps)
    idx = starts[:, None] + np.arange(FRAMES)[None, :] * SAMPLE_S * fps  # (N, 20) fractional
    bad = np.concatenate([[0], np.cumsum(~take.valid)])
    first, last = np.floor(idx[:, 0]).astype(int), np.ceil(idx[:, -1]).astype(int)
    ok = bad[last + 1] - bad[first] == 0 if len(idx) else np.zeros(0, bool)
    return idx[ok], starts[ok]


def human_windows(take: Take) -> np.ndarray:
    """The skeleton of every window, (N, 20, 21, 3): for takes without an object (CMU)."""
    idx, _ = _window_samples(take)
    human = _sample(take.skeleton.astype(np.float64), idx.ravel())
    return human.reshape(len(idx), FRAMES, -1, 3).astype(np.float32)


def take_windows(take: Take) -> dict[str, np.ndarray]:
    """The windows of one take, as arrays (see the module docstring)."""
    if not take.meta.has_object:
        return {}
    idx, starts = _window_samples(take)
    if len(idx) == 0:
        return {}
    fps = take.fps
    flat = idx.ravel()
    human = _sample(take.skeleton.astype(np.float64), flat).reshape(len(idx), FRAMES, -1, 3)
    kp = _sample(take.object_keypoints.astype(np.float64), flat).reshape(len(idx), FRAMES, -1, 3)

    # Labels relative to frame K, and the rest test over the last observed 0.1 s.
    delta = g.keypoint_delta(kp[:, K : K + 1], kp[:, K + 1 :])  # (N, 10, 6)
    step = g.keypoint_delta(kp[:, K - 1], kp[:, K])  # (N, 6)
    at_rest = (np.linalg.norm(step[:, :3], axis=-1) < REST_TRANSLATION_M) & (
        np.linalg.norm(step[:, 3:], axis=-1) < REST_ROTATION_RAD
    )
    moving = moving_label(delta)
    return {
        "human": human.astype(np.float32),
        "keypoints": kp.astype(np.float32),
        "delta": delta.astype(np.float32),
        "moving": moving.astype(np.uint8),
        "at_rest": at_rest,
        "start_s": (starts / fps).astype(np.float32),
    }


def dataset_fingerprint(directory: Path) -> str:
    """Hash of a dataset's manifest and its takes' sizes and times: the windows' cache key."""
    read_manifest(directory)  # a folder that is not a dataset is refused by name
    h = hashlib.sha256()
    h.update((directory / MANIFEST).read_bytes())
    for p in take_files(directory):
        st = p.stat()
        h.update(f"{p.name}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def build_windows(directory: str | Path) -> Windows:
    """Cut every take of a dataset folder into windows."""
    directory = Path(directory)
    manifest = read_manifest(directory)
    parts: list[dict] = []
    names, objects, actions, actors = [], [], [], []
    for entry in manifest["takes"]:
        take = load(directory / entry["file"])
        w = take_windows(take)
        if not w:
            continue
        w["take"] = np.full(len(w["human"]), len(names), dtype=np.int32)
        parts.append(w)
        names.append(entry["file"])
        objects.append(take.meta.object)
        actions.append(take.meta.action)
        actors.append(take.meta.actor)
    if not parts:
        raise ValueError(
            f"{directory}: no take yields a window (takes shorter than {WINDOW_S} s, or without object)"
        )
    arrays = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return Windows(
        **arrays,
        take_names=tuple(names),
        take_objects=tuple(objects),
        take_actions=tuple(actions),
        take_actors=tuple(actors),
    )


def load_windows(directory: str | Path) -> Windows:
    """`build_windows`, cached in the dataset folder (`windows-<fingerprint>.npz`)."""
    directory = Path(directory)
    path = directory / f"{CACHE_PREFIX}{dataset_fingerprint(directory)}.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as f:
            d = {k: f[k] for k in f.files}
        meta = json.loads(str(d.pop("meta")))
        return Windows(**d, **{k: tuple(v) for k, v in meta.items()})
    w = build_windows(directory)
    meta = {
        k: list(getattr(w, k))
        for k in ("take_names", "take_objects", "take_actions", "take_actors")
    }
    for old in directory.glob(f"{CACHE_PREFIX}*.npz"):
        if old != path:  # a cache of the folder's earlier takes
            old.unlink(missing_ok=True)
    with replacing(path) as tmp:
        np.savez(
            tmp,
            meta=np.array(json.dumps(meta)),
            **{f.name: getattr(w, f.name) for f in fields(w) if not f.name.startswith("take_")},
        )
    return w


# --- splits ---------------------------------------------------------------------------------

# The paper's proportions of train / val / seen-test (12,908 / 3,227 / 1,747).
SPLIT_FRACTIONS = (0.722, 0.180, 0.098)


def split_takes(take_objects, take_actions, *, seed: int = 0) -> np.ndarray:
    """A split per take: unseen for chairs 3 and 4; the rest train / val / test by take, drawn
    within each action so that every action lands in all three in the paper's proportions
    (and, with a few takes per object, every object too; `coverage` checks)."""
    rng = np.random.default_rng(seed)
    out = np.empty(len(take_objects), dtype=object)
    groups: dict[str, list[int]] = {}
    for i, (o, a) in enumerate(zip(take_objects, take_actions, strict=True)):
        if o in UNSEEN_OBJECTS:
            out[i] = Split.UNSEEN
        else:
            groups.setdefault(a, []).append(i)
    for action in sorted(groups):
        members = list(groups[action])
        rng.shuffle(members)
        n = len(members)
        # The smaller splits get at least one take each wherever a group has three.
        n_test = max(1 if n >= 3 else 0, round(SPLIT_FRACTIONS[2] * n))
        n_val = max(1 if n >= 3 else 0, round(SPLIT_FRACTIONS[1] * n))
        for k, i in enumerate(members):
            out[i] = Split.TEST if k < n_test else Split.VAL if k < n_test + n_val else Split.TRAIN
    return out


def split_windows(
    windows: Windows, mode: SplitMode = SplitMode.TAKE, *, seed: int = 0
) -> np.ndarray:
    """A split per window (N,), object array of `Split`."""
    objects = windows.objects
    if mode is SplitMode.TAKE:
        per_take = split_takes(windows.take_objects, windows.take_actions, seed=seed)
        return per_take[windows.take]
    rng = np.random.default_rng(seed)
    out = np.empty(len(windows), dtype=object)
    unseen = np.isin(objects, UNSEEN_OBJECTS)
    out[unseen] = Split.UNSEEN
    seen = np.flatnonzero(~unseen)
    rng.shuffle(seen)
    n_train = round(SPLIT_FRACTIONS[0] * len(seen))
    n_val = round(SPLIT_FRACTIONS[1] * len(seen))
    out[seen[:n_train]] = Split.TRAIN
    out[seen[n_train : n_train + n_val]] = Split.VAL
    out[seen[n_train + n_val :]] = Split.TEST
    return out


def split_counts(windows: Windows, splits: np.ndarray) -> dict:
    """Window counts per split, at rest at K (the paper's protocol) and over all windows."""
    doc = {}
    for name, mask in (("at_rest", windows.at_rest), ("all", np.ones(len(windows), dtype=bool))):
        counts = {s.value: int(((splits == s) & mask).sum()) for s in Split}
        counts["seen"] = counts["train"] + counts["val"] + counts["test"]
        doc[name] = counts
    return doc


def coverage(windows: Windows, splits: np.ndarray) -> dict[str, list[str]]:
    """Objects and actions (of seen objects) missing from some split: empty lists when all present."""
    missing: dict[str, list[str]] = {}
    objs, acts = windows.objects, windows.actions
    for s in (Split.TRAIN, Split.VAL, Split.TEST):
        m = splits == s
        seen = ~np.isin(objs, UNSEEN_OBJECTS)
        lacking = sorted(set(objs[seen]) - set(objs[m])) + sorted(set(acts[seen]) - set(acts[m]))
        missing[s.value] = [str(x) for x in lacking]
    return missing
