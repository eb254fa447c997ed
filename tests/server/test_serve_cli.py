"""`hogcn serve`: starts from flags and HOGCN_* variables, refuses a bad checkpoint or cache with
a clear message and a non-zero exit, and answers curl."""

import json
import shutil
import subprocess
import sys

import pytest

from server.launch import serve
from tests.server.conftest import window_body


def _serve(*args, env=None, timeout=60):
    import os

    return subprocess.run([sys.executable, "-m", "hogcn", "serve", "--no-viewer", *args],
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})  # fmt: skip


def test_missing_or_corrupt_checkpoint_exits_with_a_message(tmp_path):
    r = _serve("--checkpoint", str(tmp_path / "nope.pt"))
    assert r.returncode != 0 and "nope.pt does not exist" in r.stderr
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x80\x04garbage")
    r = _serve("--checkpoint", str(bad))
    assert r.returncode != 0 and "cannot be loaded safely" in r.stderr
    r = _serve(env={"HOGCN_METHOD": "pointnet"})
    assert r.returncode != 0 and "pointnet" in r.stderr
    r = _serve("--port", "99999")
    assert r.returncode != 0 and "port" in r.stderr and "99999" in r.stderr


def test_corrupt_descriptor_cache_exits_with_a_message(tmp_path, monkeypatch):
    from descriptors import cache

    backup = tmp_path / "backup.npz"
    shutil.copy(cache.DEFAULT_CACHE, backup)
    try:
        cache.DEFAULT_CACHE.write_bytes(b"PK\x03\x04 truncated")
        r = _serve()
        assert r.returncode != 0 and "descriptor cache" in r.stderr
    finally:
        shutil.copy(backup, cache.DEFAULT_CACHE)


def test_curl_post_and_environment_settings(windows, tmp_path):
    if shutil.which("curl") is None:
        pytest.fail("curl is needed for this test (apt-get install -y curl)")
    body = tmp_path / "window.json"
    body.write_text(json.dumps(window_body(windows, 6, "box7")))
    with serve(env={"HOGCN_API_KEY": "k", "HOGCN_MAX_BATCH": "8"}) as s:
        out = subprocess.run(["curl", "-sf", "-X", "POST", f"{s.http}/predict", "-H", "Authorization: Bearer k",
                              "-H", "Content-Type: application/json", "--data-binary", f"@{body}"],
                             capture_output=True, text=True, timeout=30)  # fmt: skip
        assert out.returncode == 0, out.stderr
        doc = json.loads(out.stdout)
        assert len(doc["human"]) == 10 and doc["model"]["name"] == "hogcn"
        out = subprocess.run(["curl", "-s", "-o", "/dev/null", "-w", "%{http_code}", "-X", "POST",
                              f"{s.http}/predict", "--data-binary", f"@{body}"], capture_output=True, text=True)  # fmt: skip
        assert out.stdout == "401"
