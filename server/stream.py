"""One WebSocket stream: hello, then windows or capture-rate frames, predictions back.

Two tasks per stream: the reader parses messages and queues windows; the writer takes the oldest
queued window, waits for its prediction and sends it. The queue holds `stream_queue` windows;
when a new one arrives to a full queue the oldest is dropped (newest wins) and the next reply's
`dropped` says how many so far. A slow consumer therefore blocks only its own writer.
"""

import asyncio
import contextlib
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import orjson
from pydantic import ValidationError
from starlette.websockets import WebSocket, WebSocketDisconnect

from server import schemas
from server.convert import to_model
from server.resample import OrderError, Resampler
from server.schemas import dumps

J, K = schemas.JOINTS, schemas.KEYPOINTS


@dataclass
class Pending:
    human: np.ndarray  # (10, 21, 3) metres, Z up
    keypoints: np.ndarray
    arrived: float
    seq: int | None = None
    frame: int | None = None
    interpolated: int = 0
    object: str | None = None  # a window message's own object, axes and units, if it names them
    up: str | None = None
    units: str | None = None


class ClosingError(Exception):
    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code, self.reason = code, reason


class StreamSession:
    def __init__(self, service, ws: WebSocket) -> None:
        self.service, self.ws = service, ws
        self.settings = service.settings
        self.metrics = service.metrics
        self.hello: schemas.Hello | None = None
        self.queue: deque[Pending] = deque()
        self.wake = asyncio.Event()
        self.send_lock = asyncio.Lock()
        self.dropped = 0
        self.bad_in_a_row = 0
        self.resampler = Resampler(J + K, self.settings.gap_max_s)
        self.id: int | None = None

    async def run(self) -> None:
        await self.ws.accept()
        s = self.settings
        token = self.ws.headers.get("authorization") or (
            f"Bearer {self.ws.query_params['token']}" if "token" in self.ws.query_params else None
        )
        if s.api_key and token != f"Bearer {s.api_key}":
            self.metrics.errors.labels("auth").inc()
            return await self._close(1008, "a bearer token is required and must match")
        if not self.service.ready:
            return await self._close(1013, "the model is not ready yet")
        self.id = self.service.open_stream(self)
        if self.id is None:
            self.metrics.errors.labels("overloaded").inc()
            return await self._close(1013, f"the server is at its limit of {s.max_streams} streams")
        writer = asyncio.create_task(self._write())
        try:
            await self._read()
        except ClosingError as c:
            await self._close(c.code, c.reason)
        except WebSocketDisconnect:
            pass
        finally:
            writer.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await writer
            self.service.close_stream(self.id)

    async def _close(self, code: int, reason: str) -> None:
        with contextlib.suppress(Exception):
            await self.ws.close(code, reason[:120])

    async def _send(self, doc: dict) -> None:
        async with self.send_lock:
            await self.ws.send_text(dumps(doc).decode())

    async def _error(self, code: str, detail: str, **ids) -> None:
        self.metrics.errors.labels(f"stream_{code}").inc()
        await self._send({"type": "error", "code": code, "detail": detail, **ids})

    async def _bad(self, code: str, detail: str, **ids) -> None:
        """A bad message: say so; too many in a row is abuse."""
        self.bad_in_a_row += 1
        if self.bad_in_a_row > self.settings.max_stream_errors:
            raise ClosingError(1008, f"{self.bad_in_a_row} bad messages in a row")
        await self._error(code, detail, **ids)

    async def _read(self) -> None:
        limit = self.settings.max_message_bytes
        while True:
            message = await self.ws.receive()
            if message["type"] == "websocket.disconnect":
                raise WebSocketDisconnect(message.get("code", 1000))
            arrived = time.perf_counter()
            text, data = message.get("text"), message.get("bytes")
            size = len(text) if text is not None else len(data or b"")
            if size > limit:
                raise ClosingError(1009, f"message of {size} bytes is over the limit of {limit}")
            if text is None:
                await self._bad("binary", f"binary message of {size} bytes: send JSON text")
                continue
            try:
                raw = orjson.loads(text)
            except orjson.JSONDecodeError as e:
                await self._bad("json", f"not JSON: {e}")
                continue
            kind = raw.get("type") if isinstance(raw, dict) else None
            self.metrics.requests.labels(
                f"stream_{kind}" if kind in ("hello", "window", "frame") else "stream_other"
            ).inc()
            if self.hello is None and kind != "hello":
                raise ClosingError(1008, 'the first message must be {"type": "hello", ...}')
            try:
                msg = schemas.CLIENT_MESSAGE.validate_python(raw)
            except ValidationError as e:
                detail, _ = schemas.describe_errors(list(e.errors()))
                ids = {
                    k: raw[k]
                    for k in ("seq", "frame")
                    if isinstance(raw, dict) and isinstance(raw.get(k), int)
                }
                await self._bad("schema", detail, **ids)
                continue
            self.bad_in_a_row = 0
            if isinstance(msg, schemas.Hello):
                await self._on_hello(msg)
            elif isinstance(msg, schemas.WindowMessage):
                self._on_window(msg, arrived)
            else:
                await self._on_frame(msg, arrived)

    async def _on_hello(self, msg: schemas.Hello) -> None:
        if self.hello is not None:
            await self._bad("order", "hello already received; open a new stream for another object")
            return
        self.hello = msg
        info = self.service.model_info
        await self._send(schemas.Ready(stream=self.id, model=info, object=msg.object,
                                       up_axis=msg.up_axis, units=msg.units).model_dump())  # fmt: skip

    def _on_window(self, msg: schemas.WindowMessage, arrived: float) -> None:
        up, units = msg.up_axis or self.hello.up_axis, msg.units or self.hello.units
        human = to_model(np.asarray(msg.human), up, units)
        kp = to_model(np.asarray(msg.object_keypoints), up, units)
        self._queue(Pending(human, kp, arrived, seq=msg.seq, object=msg.object, up=up, units=units))

    async def _on_frame(self, msg: schemas.FrameMessage, arrived: float) -> None:
        h = self.hello
        points = np.array(
            [p if p is not None else (np.nan,) * 3 for p in (*msg.human, *msg.object_keypoints)],
            dtype=np.float64,
        )
        points = to_model(points, h.up_axis, h.units)
        t = msg.t if msg.t is not None else msg.frame / h.rate_hz
        try:
            windows = self.resampler.push(msg.frame, t, points)
        except OrderError as e:
            await self._bad("order", str(e), frame=msg.frame)
            return
        for w in windows:
            if w.gap:
                await self._error("gap", f"the window ending at frame {w.frame} spans a gap "
                                  f"longer than {self.settings.gap_max_s} s in some joint or keypoint",
                                  frame=w.frame)  # fmt: skip
                continue
            self._queue(Pending(w.points[:, :J], w.points[:, J:], arrived, frame=w.frame,
                                interpolated=w.interpolated))  # fmt: skip

    def _queue(self, p: "Pending") -> None:
        if len(self.queue) >= self.settings.stream_queue:
            self.queue.popleft()
            self.dropped += 1
            self.metrics.dropped.inc()
        self.queue.append(p)
        self.wake.set()

    async def _write(self) -> None:
        while True:
            while not self.queue:
                self.wake.clear()
                await self.wake.wait()
            p = self.queue.popleft()
            h = self.hello
            up, units = p.up or h.up_axis, p.units or h.units
            try:
                body = await self.service.predict(p.human, p.keypoints, p.object or h.object,
                                                  p.arrived, up, units)  # fmt: skip
            except Exception as e:
                await self._error("internal", f"{type(e).__name__}: {e}", seq=p.seq, frame=p.frame)
                continue
            body |= {"type": "prediction", "seq": p.seq, "frame": p.frame,
                     "dropped": self.dropped, "interpolated": p.interpolated}  # fmt: skip
            await self._send(body)
            self.service.publish({"type": "prediction", "stream": self.id, "object": p.object or h.object,
                                  "human": p.human, "keypoints": p.keypoints, "prediction": body,
                                  "up_axis": up, "units": units, "rate_hz": h.rate_hz})  # fmt: skip
