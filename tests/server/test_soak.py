"""A real `hogcn serve` on loopback: 32 concurrent streams for 30 s lose no prediction and grow
the server's memory by less than 10 %; a client that leaves mid-batch costs no one an answer."""

import asyncio
import json
import time

import pytest
from websockets.asyncio.client import connect

from server.launch import serve
from tests.server.conftest import window_body

STREAMS, SECONDS, RATE_HZ = 32, 30.0, 10.0


async def _stream(url, bodies, seconds, stats):
    async with connect(url, max_size=2**22) as ws:
        await ws.send(json.dumps({"type": "hello", "object": "box"}))
        assert json.loads(await ws.recv())["type"] == "ready"
        start, seq = time.monotonic(), 0
        while time.monotonic() - start < seconds:
            await ws.send(json.dumps(bodies[seq % len(bodies)] | {"type": "window", "seq": seq}))
            reply = json.loads(await ws.recv())
            assert reply["type"] == "prediction" and reply["seq"] == seq, reply
            stats["answered"] += 1
            stats["dropped"] = max(stats["dropped"], reply["dropped"])
            seq += 1
            await asyncio.sleep(max(0.0, start + seq / RATE_HZ - time.monotonic()))
        stats["sent"] += seq


@pytest.fixture(scope="module")
def server():
    with serve() as s:
        yield s


def test_soak_32_streams(server, windows):
    bodies = [window_body(windows, i) for i in range(len(windows["human"]))]
    stats = {"sent": 0, "answered": 0, "dropped": 0}

    async def main():
        await asyncio.gather(
            *(
                _stream(server.ws, bodies, 3.0, {"sent": 0, "answered": 0, "dropped": 0})
                for _ in range(STREAMS)
            )
        )  # fmt: skip  (warm-up: allocators settle)
        before = server.rss_bytes()
        await asyncio.gather(*(_stream(server.ws, bodies, SECONDS, stats) for _ in range(STREAMS)))
        return before, server.rss_bytes()

    before, after = asyncio.run(main())
    assert stats["sent"] == stats["answered"] and stats["dropped"] == 0, stats
    # Each stream waits for its answer before sending again, so a slow machine sends fewer
    # windows: how many is the benchmark's business (`hogcn bench server`), not this test's.
    assert stats["answered"] >= STREAMS * 10, stats
    assert after < 1.10 * before, (before, after)


def test_a_client_leaving_mid_batch_costs_no_one_else(server, windows):
    body = window_body(windows, 4)

    async def leaver():
        async with connect(server.ws) as ws:
            await ws.send(json.dumps({"type": "hello", "object": "box"}))
            await ws.recv()
            for seq in range(20):
                await ws.send(json.dumps(body | {"type": "window", "seq": seq}))
        # closed without reading a single prediction

    async def stayer():
        async with connect(server.ws) as ws:
            await ws.send(json.dumps({"type": "hello", "object": "box"}))
            await ws.recv()
            for seq in range(20):
                await ws.send(json.dumps(body | {"type": "window", "seq": seq}))
                assert json.loads(await ws.recv())["seq"] == seq

    async def main():
        await asyncio.gather(*([leaver() for _ in range(8)] + [stayer() for _ in range(4)]))

    asyncio.run(main())
    import urllib.request

    with urllib.request.urlopen(f"{server.http}/health/ready") as r:
        assert json.loads(r.read())["streams"] == 0
