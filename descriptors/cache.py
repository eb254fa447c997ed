"""The descriptor cache: one `.npz` holding U for every category and a JSON `meta`.

Layout (CONVENTIONS.md, "Files and interfaces"): one float32 array (12, 5, 6) per category,
named by the category (keypoint × direction forward, backward, left, right, up × Δ tx, ty, tz,
rx, ry, rz), and `meta`, a 0-d string holding JSON with the simulation settings, the units and
a hash of everything the arrays depend on. Loading never unpickles, and a cache whose hash
disagrees with the code's models or settings is refused with the mismatch named.
"""

import hashlib
import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from importlib.metadata import version
from pathlib import Path
from zipfile import BadZipFile

import numpy as np

from capture.bodies import parts
from capture.files import replacing
from capture.objects import CONCEPTUAL_FRICTION, NUM_KEYPOINTS, Category, conceptual_model
from descriptors.simulate import DELTA_FIELDS, DIRECTIONS, SimulationSettings, descriptor

FORMAT_VERSION = 1
DEFAULT_CACHE = Path(__file__).with_name("descriptors.npz")
SHAPE = (NUM_KEYPOINTS, len(DIRECTIONS), len(DELTA_FIELDS))


class DescriptorCacheError(ValueError):
    """A descriptor cache that is missing, corrupt, or stale for the current code."""


def _model_fingerprint(category: Category) -> str:
    """Hash of what a category's simulated body is: keypoints, mass, friction, parts.

    Every number is rounded to 10⁻⁹ (nanometres, nanoradians) before hashing: the parts'
    sizes and orientations come from trigonometry whose last bit differs between CPUs (numpy
    picks its SIMD kernels by instruction set), and a cache must not turn stale on another
    machine for a difference of 10⁻¹⁷ m."""
    m = conceptual_model(category)
    doc = {
        "category": category.value,
        "dims": asdict(m.dims),
        "mass_kg": m.mass_kg,
        "friction": CONCEPTUAL_FRICTION[category],
        "keypoints": m.keypoints.tolist(),
        "parts": [
            [p.shape.value, list(p.size), list(p.position), list(p.orientation), p.mass_fraction]
            for p in parts(m)
        ],
    }
    return hashlib.sha256(json.dumps(_rounded(doc), sort_keys=True).encode()).hexdigest()[:16]


def _rounded(value):
    """`value` (nested dicts, lists, tuples and numbers) with every float rounded to 9 decimals;
    -0.0 becomes 0.0, so that a sign of zero does not count either."""
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v) for v in value]
    if isinstance(value, float | np.floating):
        return round(float(value), 9) + 0.0
    return value


def fingerprints(settings: SimulationSettings) -> dict[str, str]:
    """Per-input hashes: one per category model, the settings, and the physics engine."""
    out = {c.value: _model_fingerprint(c) for c in Category}
    out["settings"] = hashlib.sha256(settings.to_json().encode()).hexdigest()[:16]
    out["engine"] = f"pybullet {version('pybullet')}, format {FORMAT_VERSION}"
    return out


def cache_hash(settings: SimulationSettings) -> str:
    doc = json.dumps(fingerprints(settings), sort_keys=True)
    return hashlib.sha256(doc.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class DescriptorSet:
    """U for every category, as loaded from (or built for) a cache file."""

    arrays: dict[Category, np.ndarray]  # each (12, 5, 6) float32
    settings: SimulationSettings
    hash: str

    def __getitem__(self, category: Category | str) -> np.ndarray:
        return self.arrays[Category(category)]


def _one(args: tuple[Category, SimulationSettings]) -> np.ndarray:
    category, settings = args
    return descriptor(conceptual_model(category), settings)


def build(
    settings: SimulationSettings = SimulationSettings(), *, workers: int = 1, progress=None
) -> DescriptorSet:
    """Simulate every category. Each response starts from a fresh world, so the result does
    not depend on the order or the number of worker processes."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers!r}")
    jobs = [(c, settings) for c in Category]
    arrays: dict[Category, np.ndarray] = {}
    if workers == 1:
        results = map(_one, jobs)
    else:
        pool = ProcessPoolExecutor(max_workers=workers)
        results = pool.map(_one, jobs)
    try:
        for (category, _), U in zip(jobs, results, strict=True):
            arrays[category] = U
            if progress is not None:
                progress(category)
    finally:
        if workers > 1:
            pool.shutdown()
    return DescriptorSet(arrays, settings, cache_hash(settings))


def save(descriptors: DescriptorSet, path: str | Path) -> Path:
    path = Path(path)
    meta = {
        "format_version": FORMAT_VERSION,
        "hash": descriptors.hash,
        "fingerprints": fingerprints(descriptors.settings),
        "settings": asdict(descriptors.settings),
        "directions": list(DIRECTIONS),
        "fields": list(DELTA_FIELDS),
        "units": {"translation": "m", "rotation": "rad (rotation vector)", "impulse": "N*s"},
        "masses_kg": {c.value: conceptual_model(c).mass_kg for c in Category},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    with replacing(path) as tmp:  # a crash mid-write never leaves a half cache behind
        np.savez(
            tmp,
            meta=np.array(json.dumps(meta, sort_keys=True)),
            **{c.value: descriptors.arrays[c].astype(np.float32) for c in Category},
        )
    return path


def _mismatch(meta: dict, settings: SimulationSettings) -> str:
    """Which inputs of the cache differ from the code's, in words."""
    stored = meta.get("fingerprints", {})
    now = fingerprints(settings)
    changed = [k for k in now if stored.get(k) != now[k]]
    details = []
    for k in changed:
        if k == "settings":
            old = meta.get("settings", {})
            diffs = [
                f"{f}={old.get(f)!r} (cache) vs {v!r} (code)"
                for f, v in asdict(settings).items()
                if old.get(f) != v
            ]
            details.append("settings: " + ", ".join(diffs or ["changed"]))
        elif k == "engine":
            details.append(f"engine: {stored.get(k)!r} (cache) vs {now[k]!r} (code)")
        else:
            details.append(f"{k} model")
    return "; ".join(details) or "unknown inputs"


def load(
    path: str | Path = DEFAULT_CACHE, settings: SimulationSettings = SimulationSettings()
) -> DescriptorSet:
    """Load and check a cache against the code's current models and `settings`."""
    path = Path(path)
    hint = f"rebuild it with `hogcn descriptors build --out {path}`"
    if not path.is_file():
        raise DescriptorCacheError(f"descriptor cache {path} does not exist; {hint}")
    try:
        with np.load(path, allow_pickle=False) as f:
            contents = {k: f[k] for k in f.files}
    except (BadZipFile, OSError, ValueError, EOFError) as e:
        raise DescriptorCacheError(f"descriptor cache {path} is corrupt ({e}); {hint}") from None
    if "meta" not in contents:
        raise DescriptorCacheError(f"descriptor cache {path} has no 'meta' entry; {hint}")
    try:
        meta = json.loads(str(contents["meta"]))
    except json.JSONDecodeError as e:
        raise DescriptorCacheError(
            f"descriptor cache {path}: 'meta' is not JSON ({e}); {hint}"
        ) from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise DescriptorCacheError(
            f"descriptor cache {path} has format_version {meta.get('format_version')!r}, "
            f"expected {FORMAT_VERSION}; {hint}"
        )
    arrays = {}
    for c in Category:
        if c.value not in contents:
            raise DescriptorCacheError(f"descriptor cache {path} has no array {c.value!r}; {hint}")
        a = contents[c.value]
        if a.shape != SHAPE or a.dtype != np.float32:
            raise DescriptorCacheError(
                f"descriptor cache {path}: {c.value!r} is {a.dtype} {a.shape}, expected float32 {SHAPE}"
            )
        if not np.all(np.isfinite(a)):
            raise DescriptorCacheError(
                f"descriptor cache {path}: {c.value!r} holds NaN or infinity"
            )
        arrays[c] = a
    expected = cache_hash(settings)
    if meta.get("hash") != expected:
        raise DescriptorCacheError(
            f"descriptor cache {path} is stale: hash {meta.get('hash')!r}, expected {expected!r} "
            f"(changed: {_mismatch(meta, settings)}); {hint}"
        )
    return DescriptorSet(arrays, settings, expected)
