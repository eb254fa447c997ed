"""WS /stream: hello, windows and capture-rate frames, gaps, order, limits, slow consumers."""

import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from server.app import create_app
from server.settings import Settings
from tests.server.conftest import as_array, wait_ready, window_body


def _hello(ws, **kw):
    ws.send_json({"type": "hello", "object": "box7", **kw})
    ready = ws.receive_json()
    assert ready["type"] == "ready" and ready["model"]["name"] == "hogcn", ready
    return ready


def _frame(take, f, lost=()):
    human = take.skeleton[f].tolist()
    for j in lost:
        human[j] = None
    return {"type": "frame", "frame": f, "t": f / take.fps, "human": human,
            "object_keypoints": take.object_keypoints[f].tolist()}  # fmt: skip


def test_windows_are_answered_with_their_seq(client, windows):
    with client.websocket_connect("/stream") as ws:
        _hello(ws)
        for seq in (7, 3, 11):  # out of order is fine: seq is only echoed
            ws.send_json(window_body(windows, seq) | {"type": "window", "seq": seq})
            m = ws.receive_json()
            assert m["type"] == "prediction" and m["seq"] == seq and m["dropped"] == 0
            assert m["latency_ms"] > 0
            one = client.post("/predict", json=window_body(windows, seq, "box7")).json()
            assert np.abs(as_array(m["human"]) - as_array(one["human"])).max() < 2e-6


def test_frames_at_capture_rate_give_the_dataset_windows(client, demo_take, windows):
    """Frames at 120 Hz, resampled by the server, predict as the 10 Hz windows of the take."""
    with client.websocket_connect("/stream") as ws:
        _hello(ws, rate_hz=demo_take.fps)
        got = []
        for f in range(int(2.0 * demo_take.fps) + 1):
            ws.send_json(_frame(demo_take, f))
            if f >= int(0.9 * demo_take.fps) and f % int(0.1 * demo_take.fps) == 0:
                got.append(ws.receive_json())  # each completed window, one at a time
        assert [g["type"] for g in got] == ["prediction"] * len(got) and len(got) == 12
        # The window completed at 1.0 s starts at 0.1 s: the take's second window.
        m = next(g for g in got if g["frame"] == int(1.0 * demo_take.fps))
        want = client.post("/predict", json=window_body(windows, 1, "box7")).json()
        assert np.abs(as_array(m["human"]) - as_array(want["human"])).max() < 1e-4
        assert m["interpolated"] == 0 and m["dropped"] == 0


def test_short_gaps_are_filled_and_flagged_long_ones_are_errors(client, demo_take):
    fps = demo_take.fps
    with client.websocket_connect("/stream") as ws:
        _hello(ws, rate_hz=fps)
        replies = []
        for f in range(int(1.3 * fps) + 1):
            lost = (4,) if int(0.42 * fps) <= f <= int(0.52 * fps) else ()  # 0.1 s without the head
            lost += (12,) if f >= int(0.75 * fps) else ()  # the left hand lost for good
            ws.send_json(_frame(demo_take, f, lost))
            if f >= int(0.9 * fps) and f % int(0.1 * fps) == 0:
                replies.append(ws.receive_json())
        first = replies[0]
        assert first["type"] == "prediction" and first["interpolated"] > 0
        assert replies[-1]["type"] == "error" and replies[-1]["code"] == "gap"
        assert "gap" in replies[-1]["detail"]


def test_bad_messages_get_errors_and_the_stream_stays_open(client, windows):
    with client.websocket_connect("/stream") as ws:
        _hello(ws)
        ws.send_text("{oops")
        assert ws.receive_json()["code"] == "json"
        ws.send_bytes(b"\x00\xff\x10")
        assert ws.receive_json()["code"] == "binary"
        ws.send_json({"type": "window", "seq": 1, "human": [[[0, 0]]]})
        e = ws.receive_json()
        assert e["code"] == "schema" and e["seq"] == 1 and "human[0]" in e["detail"]
        ws.send_json({"type": "teleport"})
        assert ws.receive_json()["code"] == "schema"
        ws.send_json({"type": "hello", "object": "box"})
        assert ws.receive_json()["code"] == "order"
        f = {
            "type": "frame",
            "t": 0.5,
            "human": [[0, 0, 1]] * 21,
            "object_keypoints": [[1, 0, 0]] * 12,
        }
        ws.send_json(f | {"frame": 10})
        ws.send_json(f | {"frame": 9, "t": 0.4})
        e = ws.receive_json()
        assert e["code"] == "order" and e["frame"] == 9
        ws.send_json(window_body(windows, 2) | {"type": "window", "seq": 2})
        assert ws.receive_json()["type"] == "prediction"


def test_protocol_abuse_and_oversize_close_the_stream(client):
    with client.websocket_connect("/stream") as ws:
        ws.send_json({"type": "window", "seq": 0})
        with pytest.raises(WebSocketDisconnect) as e:
            ws.receive_json()
        assert e.value.code == 1008
    with client.websocket_connect("/stream") as ws:
        _hello(ws)
        ws.send_text(" " * 300_000)
        with pytest.raises(WebSocketDisconnect) as e:
            ws.receive_json()
        assert e.value.code == 1009
    with client.websocket_connect("/stream") as ws:
        _hello(ws)
        for _ in range(51):
            ws.send_text("not json")
        codes = []
        with pytest.raises(WebSocketDisconnect) as e:
            while True:
                codes.append(ws.receive_json()["code"])
        assert e.value.code == 1008 and codes == ["json"] * 50


def test_stream_limit_and_api_key(windows):
    with TestClient(create_app(Settings(viewer=False, max_streams=2, api_key="k"))) as c:
        wait_ready(c)
        with c.websocket_connect("/stream") as ws:
            with pytest.raises(WebSocketDisconnect) as e:
                ws.receive_json()
            assert e.value.code == 1008
        with (
            c.websocket_connect("/stream?token=k") as a,
            c.websocket_connect("/stream", headers={"Authorization": "Bearer k"}) as b,
        ):
            _hello(a)
            _hello(b)
            with c.websocket_connect("/stream?token=k") as third:
                with pytest.raises(WebSocketDisconnect) as e:
                    third.receive_json()
                assert e.value.code == 1013
            assert (
                "hogcn_open_streams 2.0"
                in c.get("/metrics", headers={"Authorization": "Bearer k"}).text
            )


def test_a_slow_consumer_loses_old_windows_not_the_newest(client, windows):
    with client.websocket_connect("/stream") as ws:
        _hello(ws)
        for seq in range(40):  # sent at once, read after: the queue keeps the newest
            ws.send_json(window_body(windows, seq % 20) | {"type": "window", "seq": seq})
        got = []
        while not got or got[-1]["seq"] != 39:
            got.append(ws.receive_json())
        assert got[-1]["dropped"] == 40 - len(got) > 0
        assert [g["seq"] for g in got] == sorted(g["seq"] for g in got)
