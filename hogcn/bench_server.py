"""`hogcn bench server`: the service on loopback under 1, 16 and 64 concurrent WebSocket
streams, sending whole windows at 10 Hz or single frames at 120 Hz.

Round trip: from sending the message that completes a window (the window itself, or the frame
that closes its tenth 10 Hz sample) to receiving its prediction. The overhead is the one-stream
p50 round trip minus the p50 of `Predictor.predict` on one window in this process, same model,
same backend, measured in the same run. Clients and server share the machine's cores.
"""

import argparse
import asyncio
import time

import numpy as np

GOAL_OVERHEAD_MS = 1.0  # one stream, p50
GOAL_P99_MS = 20.0  # 64 streams at 10 Hz


def register(bsub) -> None:
    s = bsub.add_parser("server", help="round-trip latency and throughput of the service")
    s.add_argument("--seconds", type=float, default=10.0, help="per concurrency level and mode")
    s.add_argument("--streams", type=int, nargs="+", default=[1, 16, 64])
    s.add_argument(
        "--modes", nargs="+", default=["windows", "frames"], choices=["windows", "frames"]
    )
    s.add_argument("--json", action="store_true", help="print one JSON document")
    s.set_defaults(run=bench_server)


def _demo_take():
    from capture.synth.synthesize import dataset_specs, synthesize_take

    spec = next(s for s in dataset_specs(60, seed=3) if s.object_id.startswith("box"))
    return spec.object_id, synthesize_take(spec, seed=3)


async def _run_stream(url, mode, obj, take, windows, seconds, result):
    import orjson
    from websockets.asyncio.client import connect

    sent_at: dict[int, float] = {}
    rtts: list[float] = []
    server_ms: list[float] = []
    counts = {"sent": 0, "predictions": 0, "errors": 0, "dropped": 0}
    async with connect(url, max_size=2**22, compression=None) as ws:
        await ws.send(orjson.dumps({"type": "hello", "object": obj, "rate_hz": take.fps}).decode())
        orjson.loads(await ws.recv())
        done = asyncio.Event()

        async def receive():
            while True:
                try:
                    msg = orjson.loads(await asyncio.wait_for(ws.recv(), 5.0))
                except TimeoutError:
                    if done.is_set():
                        return
                    continue
                now = time.perf_counter()
                if msg["type"] == "prediction":
                    server_ms.append(msg["latency_ms"])
                    key = msg["seq"] if mode == "windows" else msg["frame"]
                    if key in sent_at:
                        rtts.append(now - sent_at.pop(key))
                    counts["predictions"] += 1
                    counts["dropped"] = max(counts["dropped"], msg["dropped"])
                else:
                    counts["errors"] += 1
                if done.is_set() and not sent_at:
                    return

        reader = asyncio.create_task(receive())
        start = time.perf_counter()
        rate = 10.0 if mode == "windows" else take.fps
        i = 0
        # Streams start at random phases, as independent captures would.
        await asyncio.sleep(np.random.default_rng(id(result) % 2**32).uniform(0, 1 / rate))
        while time.perf_counter() - start < seconds:
            if mode == "windows":
                w = i % len(windows["human"])
                text = orjson.dumps({"type": "window", "seq": i, "human": windows["human"][w, :10],
                                     "object_keypoints": windows["keypoints"][w, :10]},
                                    option=orjson.OPT_SERIALIZE_NUMPY).decode()  # fmt: skip
                sent_at[i] = time.perf_counter()
            else:
                f = i % take.num_frames  # the take on a loop (its seam is a jump, once)
                text = orjson.dumps({"type": "frame", "frame": i, "t": i / take.fps,
                                     "human": take.skeleton[f], "object_keypoints": take.object_keypoints[f]},
                                    option=orjson.OPT_SERIALIZE_NUMPY).decode()  # fmt: skip
                sent_at[i] = time.perf_counter()
                if len(sent_at) > 4 * int(take.fps):  # frames that completed no window
                    for k in sorted(sent_at)[: -int(take.fps)]:
                        del sent_at[k]
            await ws.send(text)
            counts["sent"] += 1
            i += 1
            await asyncio.sleep(max(0.0, start + i / rate - time.perf_counter()))
        done.set()
        if mode == "frames":
            sent_at.clear()
        try:
            await asyncio.wait_for(reader, 10.0)
        except TimeoutError:
            reader.cancel()
    result["rtts"].extend(rtts)
    result["server_ms"].extend(server_ms)
    for k, v in counts.items():
        result[k] += v
    result["lost"] += len(sent_at) if mode == "windows" else 0


async def _level(url, mode, n, obj, take, windows, seconds) -> dict:
    result = {
        "rtts": [],
        "server_ms": [],
        "sent": 0,
        "predictions": 0,
        "errors": 0,
        "dropped": 0,
        "lost": 0,
    }
    began = time.perf_counter()
    await asyncio.gather(
        *(_run_stream(url, mode, obj, take, windows, seconds, result) for _ in range(n))
    )
    wall = time.perf_counter() - began
    rtt = np.array(result.pop("rtts")) * 1e3
    server = np.array(result.pop("server_ms"))
    return {
        "mode": mode, "streams": n, **result,
        "p50_ms": round(float(np.percentile(rtt, 50)), 3) if len(rtt) else None,
        "p99_ms": round(float(np.percentile(rtt, 99)), 3) if len(rtt) else None,
        "predictions_per_s": round(result["predictions"] / wall, 1),
        "server_p50_ms": round(float(np.percentile(server, 50)), 3) if len(server) else None,
    }  # fmt: skip


def _in_process_p50(windows, obj, pause_s: float, repeats: int) -> float:
    """p50 of `Predictor.predict` on one window, calls `pause_s` apart: a call after 100 ms idle
    costs about twice a back-to-back one on these machines (caches, clocks), so the overhead is
    taken against calls paced like the stream's."""
    from model import Predictor

    p = Predictor.load()
    h, k = windows["human"][:1, :10], windows["keypoints"][:1, :10]
    for _ in range(20):
        p.predict(h, k, [obj])
    times = []
    for i in range(repeats):
        j = i % len(windows["human"])
        h, k = windows["human"][j : j + 1, :10], windows["keypoints"][j : j + 1, :10]
        t = time.perf_counter()
        p.predict(h, k, [obj])
        times.append(time.perf_counter() - t)
        time.sleep(pause_s)
    return float(np.percentile(times, 50) * 1e3)


def bench_server(args: argparse.Namespace) -> int:
    from capture.windows import take_windows
    from hogcn.cli import emit
    from server.launch import serve

    obj, take = _demo_take()
    windows = take_windows(take)
    hot = _in_process_p50(windows, obj, 0.0, 300)
    in_process = _in_process_p50(windows, obj, 0.1, 60)  # paced like one stream at 10 Hz
    rows = []
    with serve() as running:
        for mode in args.modes:
            for n in args.streams:
                rows.append(
                    asyncio.run(_level(running.ws, mode, n, obj, take, windows, args.seconds))
                )
        rss = running.rss_bytes()
    one = next((r for r in rows if r["mode"] == "windows" and r["streams"] == 1), None)
    overhead = round(one["p50_ms"] - in_process, 3) if one and one["p50_ms"] is not None else None
    doc = {"in_process_p50_ms": round(in_process, 3), "in_process_back_to_back_p50_ms": round(hot, 3), "overhead_p50_ms_one_stream": overhead,
           "server_rss_mb": round(rss / 2**20, 1), "seconds_per_level": args.seconds, "levels": rows,
           "goals": {"overhead_p50_ms": GOAL_OVERHEAD_MS, "p99_ms_64_streams_windows": GOAL_P99_MS}}  # fmt: skip
    lines = [f"in-process Predictor.predict, one window: p50 {in_process:.2f} ms at 10 Hz "
             f"({hot:.2f} ms back to back); "
             f"service overhead (one stream, p50): {overhead} ms (goal < {GOAL_OVERHEAD_MS} ms)",
             f"{'mode':<8} {'streams':>7} {'sent':>8} {'predictions':>11} {'pred/s':>8} {'dropped':>7} "
             f"{'errors':>6} {'p50 ms':>8} {'p99 ms':>8} {'server p50':>10}"]  # fmt: skip
    for r in rows:
        lines.append(f"{r['mode']:<8} {r['streams']:>7} {r['sent']:>8} {r['predictions']:>11} {r['predictions_per_s']:>8} "
                     f"{r['dropped']:>7} {r['errors']:>6} {r['p50_ms']!s:>8} {r['p99_ms']!s:>8} {r['server_p50_ms']!s:>10}")  # fmt: skip
    lines.append(
        f"server RSS at the end: {doc['server_rss_mb']} MB; 64 streams at 10 Hz goal: p99 < {GOAL_P99_MS} ms, nothing dropped"
    )
    emit(doc, as_json=args.json, text="\n".join(lines))
    return 0
