"""A small WebSocket client of the service, for labs' own code and for `hogcn stream`.

    import asyncio
    from server.client import StreamClient

    async def main():
        async with StreamClient("ws://127.0.0.1:8000/stream", object="box7", rate_hz=120) as c:
            await c.send_frame(0, 0.0, human, keypoints)   # (21, 3), (12, 3); NaN = lost
            reply = await c.receive()                       # {"type": "prediction", ...}

    asyncio.run(main())

`replay(take, url)` streams a whole take at its real rate and returns every reply and the
round-trip latencies.
"""

import asyncio
import time
from dataclasses import dataclass, field

import numpy as np
import orjson


class StreamClient:
    def __init__(
        self,
        url: str,
        object: str,
        *,
        up_axis: str = "z",
        units: str = "m",
        rate_hz: float = 120.0,
        token: str | None = None,
    ) -> None:
        self.url, self.object, self.up_axis, self.units = url, object, up_axis, units
        self.rate_hz, self.token = rate_hz, token
        self.ws = None
        self.ready: dict | None = None

    async def __aenter__(self) -> "StreamClient":
        from websockets.asyncio.client import connect

        headers = {"Authorization": f"Bearer {self.token}"} if self.token else None
        self.ws = await connect(
            self.url, max_size=2**22, compression=None, additional_headers=headers
        )
        await self._send({"type": "hello", "object": self.object, "up_axis": self.up_axis,
                          "units": self.units, "rate_hz": self.rate_hz})  # fmt: skip
        self.ready = orjson.loads(await self.ws.recv())
        if self.ready.get("type") != "ready":
            raise ConnectionError(f"the service refused the stream: {self.ready}")
        return self

    async def __aexit__(self, *exc) -> None:
        await self.ws.close()

    async def _send(self, doc: dict) -> None:
        await self.ws.send(orjson.dumps(doc, option=orjson.OPT_SERIALIZE_NUMPY).decode())

    async def send_frame(self, frame: int, t: float, human, keypoints) -> None:
        """One capture frame; NaN rows (lost joints or keypoints) go as null."""
        await self._send({"type": "frame", "frame": int(frame), "t": float(t),
                          "human": _points(human), "object_keypoints": _points(keypoints)})  # fmt: skip

    async def send_window(self, seq: int, human, keypoints) -> None:
        """A whole window: (10, 21, 3) and (10, 12, 3) at 10 Hz."""
        await self._send({"type": "window", "seq": int(seq), "human": np.asarray(human),
                          "object_keypoints": np.asarray(keypoints)})  # fmt: skip

    async def receive(self, timeout: float | None = None) -> dict:
        return orjson.loads(await asyncio.wait_for(self.ws.recv(), timeout))


def _points(a) -> list:
    a = np.asarray(a, dtype=np.float64)
    return [None if np.isnan(p).any() else p.tolist() for p in a]


def percentile_ms(latencies_ms, q: float) -> float | None:
    """The q-th percentile of latencies, rounded to the microsecond; None when there are none."""
    lat = np.asarray(latencies_ms)
    return round(float(np.percentile(lat, q)), 3) if len(lat) else None


@dataclass
class ReplayResult:
    frames: int = 0
    replies: list = field(default_factory=list)
    latencies_ms: list = field(default_factory=list)

    def summary(self) -> dict:
        kinds = [r["type"] for r in self.replies]
        return {
            "frames_sent": self.frames,
            "predictions": kinds.count("prediction"),
            "errors": kinds.count("error"),
            "dropped": max((r.get("dropped", 0) for r in self.replies), default=0),
            "round_trip_p50_ms": percentile_ms(self.latencies_ms, 50),
            "round_trip_p99_ms": percentile_ms(self.latencies_ms, 99),
        }


async def replay(take, url: str, *, realtime: bool = True, loops: int = 1, token: str | None = None,
                 on_reply=None, keep_replies: bool = True) -> ReplayResult:  # fmt: skip
    """Stream `take` frame by frame at its rate (`loops` times; 0 = forever), collecting replies.
    Frame ids and times run on across loops, with a one-second jump between them (the service
    restarts its 10 Hz grid there)."""
    result = ReplayResult()
    sent_at: dict[int, float] = {}
    async with StreamClient(url, take.meta.object, rate_hz=take.fps, token=token) as c:

        async def reader():
            while True:
                reply = await c.receive()
                if keep_replies:
                    result.replies.append(reply)
                if reply.get("frame") in sent_at:
                    result.latencies_ms.append(
                        (time.perf_counter() - sent_at.pop(reply["frame"])) * 1e3
                    )
                if on_reply is not None:
                    on_reply(reply)

        task = asyncio.create_task(reader())
        frame_id, loop = 0, 0
        try:
            while loops == 0 or loop < loops:
                start = time.perf_counter()
                for f in range(take.num_frames):
                    if not take.valid[f]:
                        continue
                    human, kp = take.skeleton[f], take.object_keypoints[f]
                    sent_at[frame_id] = time.perf_counter()
                    await c.send_frame(frame_id, frame_id / take.fps, human, kp)
                    result.frames += 1
                    frame_id += 1
                    if len(sent_at) > 4 * take.fps:
                        for k in sorted(sent_at)[: -int(take.fps)]:
                            del sent_at[k]
                    if realtime:
                        await asyncio.sleep(
                            max(0.0, start + (f + 1) / take.fps - time.perf_counter())
                        )
                frame_id += int(take.fps)  # the pause between loops, in frame ids too
                loop += 1
            await asyncio.sleep(0.5)  # the last predictions
        finally:
            task.cancel()
    return result
