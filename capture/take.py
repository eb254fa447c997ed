"""A take: one recording (real or synthetic) of a person and an object, as one `.npz` file.

Keys (CONVENTIONS.md, "Files and interfaces"; nothing else is allowed in the file):
    skeleton          float32 (T, 21, 3)  metres, Z up, world frame
    object_keypoints  float32 (T, 12, 3)  metres, Z up, world frame (NaN for a take without object)
    object_pose       float32 (T, 7)      x, y, z, qx, qy, qz, qw of the object's local frame
    moving            uint8   (T,)        1 while the object moves (from its keypoints, or the source's flag)
    valid             bool    (T,)        False where the capture has a gap
    fps               float64 ()          frame rate, Hz
    format_version    int64   ()          FORMAT_VERSION
    meta              str     ()          JSON: object, category, actor, action, source, has_object, …
    contact           uint8   (T, 2)      synthetic takes only: left and right hand touching the object

Loading validates and explains: a take 1000× too large is millimetres given as metres, a rigid
bone that stretches names itself and its spread, a gap is marked rather than filled.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from capture.files import replacing
from capture.objects import CATALOGUE, NUM_KEYPOINTS, Category
from capture.skeleton import NUM_JOINTS, BoneTolerance, worst_bone

FORMAT_VERSION = 1
REQUIRED_KEYS = frozenset(
    {
        "skeleton",
        "object_keypoints",
        "object_pose",
        "moving",
        "valid",
        "fps",
        "format_version",
        "meta",
    }
)
OPTIONAL_KEYS = frozenset({"contact"})
MANIFEST = "manifest.json"
CACHE_PREFIX = "windows-"  # derived files in a dataset folder, not takes


class TakeError(ValueError):
    """A take file that is malformed, or whose content cannot be right; the message says why."""


@dataclass(frozen=True)
class TakeMeta:
    """What a take is of. `object` is an instance id of the catalogue, or None without object."""

    actor: str
    action: str
    source: str
    object: str | None = None
    category: Category | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.object is not None:
            if self.object not in CATALOGUE:
                raise TakeError(
                    f"meta.object {self.object!r} is not in the catalogue ({', '.join(CATALOGUE)})"
                )
            expected = CATALOGUE[self.object].category
            if self.category is not None and Category(self.category) is not expected:
                raise TakeError(
                    f"meta.category {self.category!r} disagrees with object {self.object!r} ({expected})"
                )
            object.__setattr__(self, "category", expected)

    @property
    def has_object(self) -> bool:
        return self.object is not None

    def to_json(self) -> str:
        doc = {
            "actor": self.actor,
            "action": self.action,
            "source": self.source,
            "object": self.object,
            "category": None if self.category is None else Category(self.category).value,
            "has_object": self.has_object,
            **self.extra,
        }
        return json.dumps(doc, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "TakeMeta":
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as e:
            raise TakeError(f"meta is not JSON: {e}") from None
        if not isinstance(doc, dict):
            raise TakeError(f"meta must be a JSON object, got {type(doc).__name__}")
        missing = [k for k in ("actor", "action", "source", "object") if k not in doc]
        if missing:
            raise TakeError(f"meta lacks {', '.join(missing)}")
        known = {"actor", "action", "source", "object", "category", "has_object"}
        return cls(
            actor=doc["actor"],
            action=doc["action"],
            source=doc["source"],
            object=doc["object"],
            category=doc.get("category"),
            extra={k: v for k, v in doc.items() if k not in known},
        )


@dataclass(frozen=True)
class Take:
    skeleton: np.ndarray  # (T, 21, 3) float32 metres
    object_keypoints: np.ndarray  # (T, 12, 3) float32 metres
    object_pose: np.ndarray  # (T, 7) float32
    moving: np.ndarray  # (T,) uint8
    valid: np.ndarray  # (T,) bool
    fps: float
    meta: TakeMeta
    contact: np.ndarray | None = None  # (T, 2) uint8

    @property
    def num_frames(self) -> int:
        return len(self.skeleton)

    @property
    def duration_s(self) -> float:
        return self.num_frames / self.fps


def _check_shape(name: str, a: np.ndarray, shape: tuple, dtype) -> None:
    if a.shape != shape:
        raise TakeError(f"{name} has shape {a.shape}, expected {shape}")
    if a.dtype != dtype:
        raise TakeError(f"{name} has dtype {a.dtype}, expected {np.dtype(dtype)}")


def validate(take: Take, tolerance: BoneTolerance = BoneTolerance()) -> None:
    """Raise TakeError naming the first thing about `take` that cannot be right."""
    T = take.num_frames
    if T < 2:
        raise TakeError(f"skeleton has {T} frames; a take needs at least 2")
    _check_shape("skeleton", take.skeleton, (T, NUM_JOINTS, 3), np.float32)
    _check_shape("object_keypoints", take.object_keypoints, (T, NUM_KEYPOINTS, 3), np.float32)
    _check_shape("object_pose", take.object_pose, (T, 7), np.float32)
    _check_shape("moving", take.moving, (T,), np.uint8)
    _check_shape("valid", take.valid, (T,), np.bool_)
    if take.contact is not None:
        _check_shape("contact", take.contact, (T, 2), np.uint8)
    if not (1.0 <= float(take.fps) <= 2000.0):
        raise TakeError(f"fps is {take.fps!r}; expected a capture rate between 1 and 2000 Hz")
    if not take.valid.any():
        raise TakeError("valid is False on every frame: the take holds no data")

    v = take.valid
    skel = take.skeleton[v]
    if not np.all(np.isfinite(skel)):
        frame = int(np.flatnonzero(v)[np.flatnonzero(~np.isfinite(skel).all(axis=(1, 2)))[0]])
        raise TakeError(
            f"skeleton holds NaN or infinity at frame {frame}, which valid marks as captured"
        )
    if take.meta.has_object:
        for name, arr in (
            ("object_keypoints", take.object_keypoints),
            ("object_pose", take.object_pose),
        ):
            bad = ~np.isfinite(arr[v]).reshape(int(v.sum()), -1).all(axis=1)
            if bad.any():
                frame = int(np.flatnonzero(v)[np.flatnonzero(bad)[0]])
                raise TakeError(
                    f"{name} holds NaN or infinity at frame {frame}, which valid marks as captured"
                )
    elif np.isfinite(take.object_keypoints).any():
        raise TakeError("meta says the take has no object, but object_keypoints holds numbers")

    # Units: a standing adult is 1.4–2.1 m tall; its 20 bones add up to roughly 4 m.
    height = float(np.median(skel[..., 2].max(axis=1) - skel[..., 2].min(axis=1)))
    total_bone = float(
        np.median(np.linalg.norm(np.diff(skel[:, [0, 1, 2, 3, 4]], axis=1), axis=-1).sum(1))
    )
    if total_bone > 20.0 or height > 20.0:
        raise TakeError(
            f"the skeleton is {height:.0f} units tall: millimetres given as metres? "
            "(convert with capture.geometry.mm_to_m)"
        )
    if total_bone < 0.05:
        raise TakeError(
            f"the skeleton's spine is {total_bone:.4f} units long: metres given as millimetres?"
        )

    worst = worst_bone(skel, tolerance)
    if not worst.ok:
        raise TakeError(
            f"bone {worst.name} varies by {worst.spread_m * 1000:.0f} mm over the take "
            f"(tolerance {worst.tolerance_m * 1000:.0f} mm): wrong joint order or a bad solve?"
        )


def save(take: Take, path: str | Path) -> Path:
    """Validate, then write atomically."""
    validate(take)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {
        "skeleton": take.skeleton,
        "object_keypoints": take.object_keypoints,
        "object_pose": take.object_pose,
        "moving": take.moving,
        "valid": take.valid,
        "fps": np.float64(take.fps),
        "format_version": np.int64(FORMAT_VERSION),
        "meta": np.array(take.meta.to_json()),
    }
    if take.contact is not None:
        arrays["contact"] = take.contact
    with replacing(path) as tmp:
        np.savez_compressed(tmp, **arrays)
    return path


def load(path: str | Path, *, check: bool = True) -> Take:
    """Read a take file; with `check`, validate it (see `validate`). Never unpickles."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except FileNotFoundError:
        raise TakeError(f"{path}: no such take file") from None
    except Exception as e:  # zipfile, OSError, pickled arrays: all mean "not a take file"
        raise TakeError(f"{path}: not a readable take file ({type(e).__name__}: {e})") from None
    keys = set(data)
    missing = sorted(REQUIRED_KEYS - keys)
    extra = sorted(keys - REQUIRED_KEYS - OPTIONAL_KEYS)
    if missing or extra:
        raise TakeError(f"{path}: missing keys {missing}, unexpected keys {extra}")
    version = int(data["format_version"])
    if version != FORMAT_VERSION:
        raise TakeError(f"{path}: format_version {version}, this code reads {FORMAT_VERSION}")
    try:
        take = Take(
            skeleton=data["skeleton"],
            object_keypoints=data["object_keypoints"],
            object_pose=data["object_pose"],
            moving=data["moving"],
            valid=data["valid"],
            fps=float(data["fps"]),
            meta=TakeMeta.from_json(str(data["meta"])),
            contact=data.get("contact"),
        )
        if check:
            validate(take)
    except TakeError as e:
        raise TakeError(f"{path}: {e}") from None
    return take


def take_files(directory: str | Path) -> list[Path]:
    """The take files of a dataset folder, sorted: its `.npz` files less the windows cache
    (`capture.windows.load_windows`) that training and evaluation leave beside them and the
    hidden files of writes under way (`capture.files.replacing`)."""
    return [
        p
        for p in sorted(Path(directory).glob("*.npz"))
        if not p.name.startswith((CACHE_PREFIX, "."))
    ]


def write_manifest(directory: str | Path, extra: dict | None = None) -> Path:
    """List every take of a dataset folder with its metadata, in `manifest.json`."""
    directory = Path(directory)
    entries = []
    for p in take_files(directory):
        t = load(p, check=False)
        entries.append(
            {"file": p.name, "frames": t.num_frames, "fps": t.fps, **json.loads(t.meta.to_json())}
        )
    doc = {"format_version": FORMAT_VERSION, "takes": entries, **(extra or {})}
    out = directory / MANIFEST
    out.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return out


def read_manifest(directory: str | Path) -> dict:
    path = Path(directory) / MANIFEST
    if not path.is_file():
        raise TakeError(f"{directory} is not a dataset: it has no {MANIFEST}")
    return json.loads(path.read_text())
