"""Fuzzing: schemathesis over the OpenAPI document finds no 500; random and malformed WebSocket
traffic leaves the server answering everyone."""

import asyncio
import json
import urllib.request

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from server.launch import serve
from tests.server.conftest import window_body


@pytest.fixture(scope="module")
def running():
    with serve() as s:
        yield s


def test_openapi_fuzz_finds_no_server_error(running):
    """Every operation of the published document, with bodies and parameters generated from it
    (valid and not), answers below 500."""
    schema = schemathesis.openapi.from_url(f"{running.http}/openapi.json")
    operations = [op.ok() for op in schema.get_all_operations()]
    assert {o.path for o in operations} >= {"/predict", "/predict/batch", "/descriptors/{category}"}
    for op in operations:

        @given(case=op.as_strategy())
        @settings(max_examples=20, deadline=None, suppress_health_check=list(HealthCheck))
        def check(case):
            response = case.call(base_url=running.http, timeout=30)
            assert response.status_code < 500, (case.method, case.path, response.text[:300])

        check()


JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda inner: (
        st.lists(inner, max_size=25) | st.dictionaries(st.text(max_size=12), inner, max_size=6)
    ),
    max_leaves=60,
)


def _messages(base):
    """Malformed JSON, binary garbage, wrong sizes and types, out-of-order seq and frames."""
    window = base | {"type": "window"}
    return st.one_of(
        st.binary(max_size=300),
        st.text(max_size=200),
        JSONISH.map(json.dumps),
        st.builds(lambda seq: json.dumps(window | {"seq": seq}), st.integers(-(2**40), 2**40)),
        st.builds(lambda n: json.dumps(window | {"seq": 1, "human": window["human"][:n]}), st.integers(0, 12)),
        st.builds(lambda f, t: json.dumps({"type": "frame", "frame": f, "t": t, "human": [[0, 0, 1]] * 21,
                                           "object_keypoints": [[1, 0, 0]] * 12}),
                  st.integers(-5, 5), st.floats(-1, 1)),
        st.builds(lambda k: json.dumps(window | {k: "x"}), st.sampled_from(["object", "units", "up_axis", "seq"])),
    )  # fmt: skip


def test_websocket_fuzz_leaves_the_server_answering(running, windows):
    base = window_body(windows, 0)
    good = json.dumps(base | {"type": "window", "seq": 999})

    @given(st.lists(_messages(base), min_size=1, max_size=15))
    @settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
    def run(messages):
        async def go():
            async with connect(running.ws, max_size=2**22) as ws:
                await ws.send(json.dumps({"type": "hello", "object": "box"}))
                assert json.loads(await ws.recv())["type"] == "ready"
                try:
                    for m in messages:
                        await ws.send(m)
                    await ws.send(good)
                    while True:  # every reply is an error or a prediction, until ours comes
                        reply = json.loads(await asyncio.wait_for(ws.recv(), 30))
                        assert reply["type"] in ("error", "prediction"), reply
                        if reply["type"] == "error":
                            assert reply["code"] in ("json", "schema", "binary", "order", "gap")
                        elif reply["seq"] == 999:
                            break
                except ConnectionClosed as e:
                    assert e.rcvd is not None and e.rcvd.code in (1008, 1009), e

        asyncio.run(go())

    run()
    with urllib.request.urlopen(f"{running.http}/health/ready") as r:
        assert json.loads(r.read())["status"] == "ready"
    req = urllib.request.Request(f"{running.http}/predict", data=json.dumps(base).encode(),
                                 headers={"content-type": "application/json"})  # fmt: skip
    with urllib.request.urlopen(req) as r:
        assert len(json.loads(r.read())["human"]) == 10
