"""NatNet → service: forward a live Motive stream to WS /stream and collect the predictions.

    import asyncio
    from capture.natnet import NatNetClient
    from server.natnet_bridge import bridge

    result = asyncio.run(bridge("ws://127.0.0.1:8000/stream", NatNetClient("192.168.1.10"),
                                object_id="box8", on_reply=print, duration_s=60))
    print(result.summary())

Each NatNet frame becomes one frame message: the skeleton's 21 bones (global, or local ones
composed down the hierarchy) and the object's 12 keypoints, from its rigid body (the
instance's keypoints placed by the body's pose) or from a marker set of 12 numbered markers.
Frames keep Motive's frame number and timestamp and its axes (`up_axis`, metres), so the
predictions come back in Motive's frame. When Motive's frame numbers or timestamps run
backwards (a take restarted in playback, Motive restarted), ids and times are shifted to run
on with a one-second pause, where the service restarts its 10 Hz grid.
"""

import asyncio
import time
from dataclasses import dataclass, field

import numpy as np

from capture.natnet import NatNetClient, Subject
from server.client import StreamClient, percentile_ms


@dataclass
class BridgeResult:
    server_app: str = ""
    natnet_version: str = ""
    object_from: str = ""
    frames_received: int = 0
    frames_sent: int = 0
    frames_without_object: int = 0
    joints_lost: int = 0  # joint-frames sent as null
    restarts: int = 0
    replies: dict = field(default_factory=lambda: {"prediction": 0, "error": 0})
    dropped: int = 0
    latencies_ms: list = field(default_factory=list)
    unparsed_datagrams: int = 0

    def summary(self) -> dict:
        return {
            "server_app": self.server_app,
            "natnet_version": self.natnet_version,
            "object_from": self.object_from,
            "frames_received": self.frames_received,
            "frames_sent": self.frames_sent,
            "frames_without_object": self.frames_without_object,
            "joints_lost": self.joints_lost,
            "restarts": self.restarts,
            "predictions": self.replies.get("prediction", 0),
            "errors": self.replies.get("error", 0),
            "dropped": self.dropped,
            "unparsed_datagrams": self.unparsed_datagrams,
            "latency_p50_ms": percentile_ms(self.latencies_ms, 50),
            "latency_p99_ms": percentile_ms(self.latencies_ms, 99),
        }


async def bridge(
    url: str,
    natnet: NatNetClient,
    *,
    object_id: str,
    skeleton: str | None = None,
    object_body: str | None = None,
    object_markers: str | None = None,
    local_bones: bool = True,
    up_axis: str = "y",
    token: str | None = None,
    duration_s: float | None = None,
    max_frames: int | None = None,
    idle_timeout_s: float | None = 10.0,
    on_reply=None,
) -> BridgeResult:
    """Forward frames until `duration_s` or `max_frames` (both None: until cancelled).
    Latency is from a NatNet frame's arrival to the prediction made at that frame."""
    result = BridgeResult()
    async with natnet:
        info = natnet.info
        result.server_app = f"{info.app_name} {'.'.join(map(str, info.app_version))}"
        result.natnet_version = ".".join(map(str, info.natnet_version))
        model = await natnet.model_definitions()
        subject = Subject.resolve(
            model, object_id=object_id, skeleton=skeleton, object_body=object_body,
            object_markers=object_markers, local_bones=local_bones, up_axis=up_axis,
        )  # fmt: skip
        result.object_from = subject.object_from
        arrived: dict[int, float] = {}
        async with StreamClient(url, object_id, up_axis=up_axis, units="m", token=token) as ws:

            async def reader():
                while True:
                    reply = await ws.receive()
                    kind = reply.get("type", "?")
                    result.replies[kind] = result.replies.get(kind, 0) + 1
                    result.dropped = max(result.dropped, reply.get("dropped", 0))
                    sent = arrived.pop(reply.get("frame"), None)
                    if sent is not None:
                        result.latencies_ms.append((time.perf_counter() - sent) * 1e3)
                    if on_reply is not None:
                        on_reply(reply)

            task = asyncio.create_task(reader())
            start = time.monotonic()
            id_shift, t_shift, last_id, last_t = 0, 0.0, None, None
            try:
                async for frame in natnet.frames(idle_timeout_s):
                    now = time.perf_counter()
                    result.frames_received += 1
                    result.unparsed_datagrams = natnet.frames_dropped
                    fid, t = frame.frame_number + id_shift, frame.timestamp + t_shift
                    if last_id is not None and (fid <= last_id or t <= last_t):
                        id_shift += last_id + 1 - fid
                        t_shift += last_t + 1.0 - t
                        fid, t = last_id + 1, last_t + 1.0
                        result.restarts += 1
                    last_id, last_t = fid, t
                    human, keypoints = subject.read(frame)
                    result.joints_lost += int(np.isnan(human).any(axis=1).sum())
                    result.frames_without_object += int(np.isnan(keypoints).any())
                    arrived[fid] = now
                    if len(arrived) > 1000:  # frames that made no prediction (not on the grid)
                        for k in sorted(arrived)[:-500]:
                            del arrived[k]
                    await ws.send_frame(fid, t, human, keypoints)
                    result.frames_sent += 1
                    if max_frames is not None and result.frames_sent >= max_frames:
                        break
                    if duration_s is not None and time.monotonic() - start >= duration_s:
                        break
                await asyncio.sleep(0.3)  # the last predictions
            finally:
                task.cancel()
    return result
