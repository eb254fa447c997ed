"""`hogcn serve --engine ray`: two Ray Serve replicas of the app behind Ray's HTTP proxy answer
what the in-process model answers, both take requests, concurrent requests inside a replica are
batched, bad input gets its 422, a WebSocket stream works through the proxy, and nothing of Ray
is left running afterwards; bad flags and a missing Ray get exit status 2. Without Ray installed
the tests that start it are skipped, except under CI (CI=true), where they fail: `make test`
installs the `ray` extra."""

import asyncio
import importlib.util
import os
import subprocess
import sys
import time

import httpx
import numpy as np
import orjson
import pytest

from model import Predictor
from server.launch import serve, session_processes
from tests.server.conftest import as_array, window_body


def _require_ray() -> None:
    if importlib.util.find_spec("ray") is None:  # found, not imported: the CLI imports it
        text = "Ray Serve is not installed: pip install 'hogcn[ray]' (make test installs it)"
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(text)
        pytest.skip(text)


@pytest.fixture(scope="module")
def ray_server():
    """Two replicas on a local Ray instance, started by the CLI in a session of its own."""
    _require_ray()
    with serve("--engine", "ray", "--replicas", "2", ready_s=120, stop_s=30, session=True) as s:
        yield s
    # SIGINT: the CLI shuts Serve and Ray down; nothing of Ray may outlive it.
    end = time.monotonic() + 10
    while (left := session_processes(s.process.pid)) and time.monotonic() < end:
        time.sleep(0.2)
    assert s.process.returncode == 0
    assert not left, f"Ray processes left running: {_names(left)}"


def _names(pids: list[int]) -> list[str]:
    out = []
    for pid in pids:
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                out.append(f"{pid} " + f.read().replace(b"\0", b" ").decode()[:80])
        except OSError:
            pass
    return out


@pytest.fixture(scope="module")
def predictor() -> Predictor:
    return Predictor.load()


async def _post_all(url: str, bodies: list[dict]) -> list[httpx.Response]:
    async with httpx.AsyncClient(base_url=url, timeout=30) as c:
        return list(await asyncio.gather(*(c.post("/predict", json=b) for b in bodies)))


def test_replicas_answer_like_the_model_and_batch(ray_server, windows, predictor):
    idx = list(range(16))
    bodies = [window_body(windows, i) for i in idx]
    want = predictor.predict(windows["human"][idx, :10], windows["keypoints"][idx, :10],
                             ["box"] * len(idx))  # fmt: skip
    replicas, batch_sizes = set(), []
    for _ in range(5):  # Ray's router picks replicas at random: both answer within a few rounds
        answers = asyncio.run(_post_all(ray_server.http, bodies * 2))
        for k, r in enumerate(answers):
            assert r.status_code == 200, r.text
            doc, i = r.json(), k % len(idx)
            assert np.abs(as_array(doc["human"]) - want.human[i]).max() < 1e-4
            assert np.abs(as_array(doc["object_keypoints"]) - want.object_keypoints[i]).max() < 1e-4
            assert np.abs(as_array(doc["delta"]) - want.delta[i]).max() < 1e-4
            assert np.abs(as_array(doc["moving"]) - want.moving[i]).max() < 1e-4
            replicas.add(r.headers["x-replica"])
            batch_sizes.append(doc["batch_size"])
        if len(replicas) == 2 and max(batch_sizes) > 1:
            break
    assert len(replicas) == 2, f"only {replicas} answered"
    assert max(batch_sizes) > 1, "concurrent requests were never batched"


def test_bad_input_gets_422_naming_the_field(ray_server, windows):
    body = window_body(windows, 3)
    body["human"][2][4][1] = 1e9
    r = httpx.post(f"{ray_server.http}/predict", json=body, timeout=30)
    assert r.status_code == 422, r.text
    assert "human[2][4][1]" in r.json()["detail"] and "1000000000" in r.json()["detail"]
    r = httpx.post(f"{ray_server.http}/predict", json={**body, "object": "sofa"}, timeout=30)
    assert r.status_code == 422 and "sofa" in r.json()["detail"]


def test_ready_and_metrics_per_replica(ray_server):
    r = httpx.get(f"{ray_server.http}/health/ready", timeout=30)
    assert r.status_code == 200 and r.json()["status"] == "ready" and r.headers["x-replica"]
    r = httpx.get(f"{ray_server.http}/metrics", timeout=30)
    assert r.status_code == 200 and "hogcn_batch_size_bucket" in r.text


def test_a_stream_stays_on_its_replica(ray_server, windows, demo_take, predictor):
    """A WebSocket through the proxy: windows answered like the model, frames resampled into
    windows (the resampler's state lives in the replica that accepted the stream), close codes
    relayed."""
    from websockets.asyncio.client import connect
    from websockets.exceptions import ConnectionClosed

    take = demo_take
    url = ray_server.ws

    def text(doc: dict) -> str:  # a text frame: the stream answers binary ones with an error
        return orjson.dumps(doc).decode()

    async def stream() -> tuple[dict, list[dict], int | None]:
        async with connect(url) as ws:
            await ws.send(text({"type": "hello", "object": "box", "rate_hz": take.fps}))
            assert orjson.loads(await ws.recv())["type"] == "ready"
            await ws.send(text({"type": "window", "seq": 7, **window_body(windows, 4)}))
            window = orjson.loads(await ws.recv())
            frames = []
            for f in range(int(1.5 * take.fps)):  # 1.5 s of capture: windows complete after 1 s
                await ws.send(text({"type": "frame", "frame": f, "t": f / take.fps,
                                    "human": take.skeleton[f].tolist(),
                                    "object_keypoints": take.object_keypoints[f].tolist()}))  # fmt: skip
                if f % 12 == 11:  # pace at 10 Hz samples, reading what has come back
                    await asyncio.sleep(0.01)
            while True:
                try:
                    frames.append(orjson.loads(await asyncio.wait_for(ws.recv(), 3.0)))
                except TimeoutError:
                    break
        async with connect(url) as ws:  # no hello first: 1008, through the proxy
            await ws.send(text({"type": "window", "seq": 1}))
            try:
                await ws.recv()
                code = None
            except ConnectionClosed as e:
                code = e.rcvd.code if e.rcvd else None
        return window, frames, code

    window, frames, code = asyncio.run(stream())
    assert window["type"] == "prediction" and window["seq"] == 7, window
    want = predictor.predict(windows["human"][4:5, :10], windows["keypoints"][4:5, :10], ["box"])
    assert np.abs(as_array(window["human"]) - want.human[0]).max() < 1e-4
    predictions = [m for m in frames if m["type"] == "prediction"]
    assert predictions and all(m["type"] == "prediction" for m in frames), frames[:3]
    assert all(m["frame"] >= take.fps * 0.9 for m in predictions)  # a full second first
    assert code == 1008


def _cli(*args: str, hide_ray: bool = False) -> subprocess.CompletedProcess:
    hide = "import sys; sys.modules['ray'] = None; " if hide_ray else "import sys; "
    code = hide + f"from hogcn.cli import main; sys.exit(main({list(args)!r}))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)  # fmt: skip


@pytest.mark.parametrize(
    ("args", "expect"),
    [
        (("--replicas", "0"), ["--replicas", "0"]),
        (("--autoscale", "3:1"), ["--autoscale", "3:1"]),
        (("--autoscale", "many"), ["--autoscale", "many", "MIN:MAX"]),
        (("--replica-cpus", "0"), ["--replica-cpus", "0"]),
    ],
)
def test_bad_ray_flags_exit_2_naming_the_flag_and_value(args, expect):
    r = _cli("serve", "--engine", "ray", *args)
    assert r.returncode == 2, r.stderr
    assert all(e in r.stderr for e in expect), r.stderr


def test_ray_flags_need_the_ray_engine():
    r = _cli("serve", "--replicas", "4")
    assert r.returncode == 2 and "--replicas" in r.stderr and "--engine ray" in r.stderr


def test_without_ray_the_engine_names_the_extra():
    r = _cli("serve", "--engine", "ray", hide_ray=True)
    assert r.returncode == 2, r.stderr
    assert "pip install 'hogcn[ray]'" in r.stderr
