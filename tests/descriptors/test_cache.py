"""The cache: reproducible, checked on load, never unpickled."""

import dataclasses
import json

import numpy as np
import pytest

from capture.objects import Category
from descriptors import cache
from descriptors.simulate import SimulationSettings, descriptor


def test_fresh_build_equals_the_committed_cache(committed, fresh):
    assert fresh.hash == committed.hash
    for c in Category:
        assert np.array_equal(fresh[c], committed[c]), c


def test_result_does_not_depend_on_what_ran_before():
    from capture.objects import conceptual_model

    chair = conceptual_model(Category.CHAIR)
    first = descriptor(chair)
    descriptor(conceptual_model(Category.BASKET))  # another body in between
    assert np.array_equal(descriptor(chair), first)


def test_save_load_round_trip(committed, tmp_path):
    path = cache.save(committed, tmp_path / "u.npz")
    loaded = cache.load(path)
    for c in Category:
        assert np.array_equal(loaded[c], committed[c])
    with np.load(path, allow_pickle=False) as f:
        meta = json.loads(str(f["meta"]))
    assert meta["settings"]["impulse_ns"] == SimulationSettings().impulse_ns
    assert meta["hash"] == committed.hash and meta["masses_kg"]["table"] > 0


def test_stale_settings_are_named(committed, tmp_path):
    path = cache.save(committed, tmp_path / "u.npz")
    other = dataclasses.replace(SimulationSettings(), impulse_ns=4.0)
    with pytest.raises(
        cache.DescriptorCacheError, match=r"stale.*impulse_ns=5\.0 \(cache\) vs 4\.0"
    ):
        cache.load(path, other)


def test_stale_model_is_named(committed, tmp_path, monkeypatch):
    path = cache.save(committed, tmp_path / "u.npz")
    from capture import objects

    bigger = dataclasses.replace(objects.CONCEPTUAL_DIMENSIONS[Category.TABLE], width=0.9)
    monkeypatch.setitem(objects.CONCEPTUAL_DIMENSIONS, Category.TABLE, bigger)
    with pytest.raises(cache.DescriptorCacheError, match="table model"):
        cache.load(path)


def test_model_fingerprint_ignores_the_last_bit_and_sees_a_micrometre(monkeypatch):
    """The parts come from trigonometry whose last bit differs between CPUs (numpy's SIMD
    kernels): one ulp must not make the cache stale, a micrometre must."""
    real_parts = cache.parts
    before = {c: cache._model_fingerprint(c) for c in Category}

    def shifted(by):
        def parts(model):
            return [
                dataclasses.replace(p, size=tuple(by(v) for v in p.size),
                                    orientation=tuple(by(v) for v in p.orientation))
                for p in real_parts(model)
            ]  # fmt: skip

        return parts

    monkeypatch.setattr(cache, "parts", shifted(lambda v: float(np.nextafter(v, 1.0))))
    assert {c: cache._model_fingerprint(c) for c in Category} == before
    monkeypatch.setattr(cache, "parts", shifted(lambda v: v + 1e-6))
    after = {c: cache._model_fingerprint(c) for c in Category}
    assert all(after[c] != before[c] for c in Category)


def test_corrupt_missing_and_pickled_caches_are_refused(committed, tmp_path):
    with pytest.raises(cache.DescriptorCacheError, match="does not exist"):
        cache.load(tmp_path / "none.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(cache.DescriptorCacheError, match="corrupt"):
        cache.load(garbage)
    # An object array would need the unpickler: np.load(allow_pickle=False) refuses it.
    pickled = tmp_path / "pickled.npz"
    arrays = {c.value: committed[c] for c in Category}
    arrays["chair"] = np.array([object()], dtype=object)
    np.savez(pickled, meta=np.array("{}"), **arrays)
    with pytest.raises(cache.DescriptorCacheError):
        cache.load(pickled)
    wrong = tmp_path / "wrong.npz"
    arrays["chair"] = np.zeros((12, 5, 5), dtype=np.float32)
    meta = json.dumps({"format_version": cache.FORMAT_VERSION})
    np.savez(wrong, meta=np.array(meta), **arrays)
    with pytest.raises(cache.DescriptorCacheError, match=r"'chair' is float32 \(12, 5, 5\)"):
        cache.load(wrong)
