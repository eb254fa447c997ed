"""`hogcn natnet` against the stand-in Motive (`hogcn natnet-sim`) and a real `hogcn serve`: the
predictions that come back through NatNet (Y up, local bones) are the ones a direct replay of
the same take gets, turned into Motive's axes."""

import asyncio
import json
import subprocess
import sys

import numpy as np
import pytest

from capture import geometry as g
from capture.take import save
from server.client import replay
from server.launch import free_port, serve

FRAMES = 480  # 4 s at 120 Hz


@pytest.fixture(scope="module")
def server():
    with serve() as s:
        yield s


def _hogcn(*args, timeout=60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hogcn", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.parametrize(("version", "bones"), [("3.1", "local"), ("4.1", "global")])
def test_bridge_predictions_match_a_direct_replay(server, demo_take, tmp_path, version, bones):
    take_path = save(demo_take, tmp_path / "take.npz")
    port = free_port()
    sim = subprocess.Popen(
        [sys.executable, "-m", "hogcn", "natnet-sim", str(take_path), "--port", str(port),
         "--natnet-version", version, "--bone-coordinates", bones, "--loops", "1"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        out = tmp_path / "replies.jsonl"
        r = _hogcn("natnet", "--server", server.ws, "--natnet-server", f"127.0.0.1:{port}",
                   "--object", demo_take.meta.object, "--bone-coordinates", bones,
                   "--frames", str(FRAMES), "--out", str(out), "--json")  # fmt: skip
    finally:
        sim.terminate()
        sim.wait(10)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["natnet_version"] == f"{version}.0.0"
    assert summary["frames_sent"] == FRAMES and summary["errors"] == 0
    assert summary["joints_lost"] == 0 and summary["frames_without_object"] == 0
    # 4 s at 10 Hz after the first full second of history: about 30 predictions.
    assert 25 <= summary["predictions"] <= 32, summary
    assert summary["latency_p50_ms"] is not None
    bridged = {
        d["frame"]: d
        for d in map(json.loads, out.read_text().splitlines())
        if d["type"] == "prediction"
    }

    direct = asyncio.run(replay(demo_take, server.ws, realtime=True)).replies
    direct = {d["frame"]: d for d in direct if d["type"] == "prediction"}
    # The stand-in numbers frames from 1 with timestamps from 0; the replay numbers from 0.
    common = [f for f in bridged if f - 1 in direct]
    assert len(common) >= 25, (sorted(bridged)[:5], sorted(direct)[:5], len(direct))
    for f in common:
        b, d = bridged[f], direct[f - 1]
        np.testing.assert_allclose(g.yup_to_zup(np.array(b["human"])), d["human"], atol=2e-4)
        np.testing.assert_allclose(
            g.yup_to_zup(np.array(b["object_keypoints"])), d["object_keypoints"], atol=2e-4
        )
        np.testing.assert_allclose(b["moving"], d["moving"], atol=1e-4)


def test_bridge_errors_name_the_problem(server, demo_take, tmp_path):
    take_path = save(demo_take, tmp_path / "take.npz")
    port = free_port()
    sim = subprocess.Popen(
        [sys.executable, "-m", "hogcn", "natnet-sim", str(take_path), "--port", str(port)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        r = _hogcn("natnet", "--server", server.ws, "--natnet-server", f"127.0.0.1:{port}",
                   "--object", "box7", "--object-body", "Chair", "--frames", "10")  # fmt: skip
        assert r.returncode == 2
        assert (
            "no rigid body 'Chair' in the stream; skeletons: Actor; rigid bodies: Object"
            in r.stderr
        )
        r = _hogcn("natnet", "--server", f"ws://127.0.0.1:{free_port()}/stream",
                   "--natnet-server", f"127.0.0.1:{port}", "--object", "box7", "--frames", "10")  # fmt: skip
        assert r.returncode == 1 and "cannot reach ws://127.0.0.1:" in r.stderr, r.stderr
    finally:
        sim.terminate()
        sim.wait(10)
    r = _hogcn("natnet", "--server", server.ws, "--natnet-server", f"127.0.0.1:{free_port()}",
               "--object", "box7", "--frames", "10")  # fmt: skip
    assert r.returncode == 1 and "no NAT_SERVERINFO from the NatNet server" in r.stderr
    r = _hogcn("natnet", "--natnet-server", "127.0.0.1:99999", "--object", "box7")
    assert r.returncode == 2 and "port must be 1–65535, got '99999'" in r.stderr
    r = _hogcn("natnet-sim", str(take_path), "--natnet-version", "2.9")
    assert r.returncode == 2 and "NatNet version 2.9 is not supported" in r.stderr
