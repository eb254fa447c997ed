"""`hogcn bench http`: POST /predict from C concurrent clients, back to back, for a while; for
comparing engines (`hogcn serve` on uvicorn against `--engine ray` with N replicas).

Without --url it starts each engine it is asked for (`--engines uvicorn ray:1 ray:2`) as a child
`hogcn serve` on a free loopback port and stops it afterwards. Clients share the machine's
cores with the server. The body is one window of a synthetic box take.
"""

import argparse
import asyncio
import time

import numpy as np


def register(bsub) -> None:
    h = bsub.add_parser("http", help="POST /predict throughput and latency, per engine")
    h.add_argument("--url", default=None, help="a running service (default: start each engine)")
    h.add_argument(
        "--engines", nargs="+", default=["uvicorn", "ray:1", "ray:2"],
        help="uvicorn, or ray:N for N replicas (default: uvicorn ray:1 ray:2)",
    )  # fmt: skip
    h.add_argument("--clients", type=int, nargs="+", default=[1, 16, 64])
    h.add_argument("--seconds", type=float, default=10.0, help="per level")
    h.add_argument("--json", action="store_true", help="print one JSON document")
    h.set_defaults(run=bench_http)


def _body() -> bytes:
    import orjson

    from capture.windows import take_windows
    from hogcn.bench_server import _demo_take

    obj, take = _demo_take()
    w = take_windows(take)
    i = len(w["human"]) // 2
    return orjson.dumps({"object": obj, "human": w["human"][i, :10].tolist(),
                         "object_keypoints": w["keypoints"][i, :10].tolist()})  # fmt: skip


async def _level(url: str, clients: int, seconds: float, body: bytes) -> dict:
    import httpx
    import orjson

    lat, batch, replicas, errors = [], [], {}, 0
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=30) as http:
        end = time.perf_counter() + seconds

        async def client() -> None:
            nonlocal errors
            while time.perf_counter() < end:
                t = time.perf_counter()
                r = await http.post("/predict", content=body,
                                    headers={"content-type": "application/json"})  # fmt: skip
                lat.append(time.perf_counter() - t)
                if r.status_code != 200:
                    errors += 1
                    continue
                batch.append(orjson.loads(r.content)["batch_size"])
                tag = r.headers.get("x-replica")
                if tag:
                    replicas[tag] = replicas.get(tag, 0) + 1

        t0 = time.perf_counter()
        await asyncio.gather(*(client() for _ in range(clients)))
        wall = time.perf_counter() - t0
    ms = np.asarray(lat) * 1e3
    return {
        "clients": clients,
        "requests": len(lat),
        "errors": errors,
        "requests_per_s": round(len(lat) / wall, 1),
        "p50_ms": round(float(np.percentile(ms, 50)), 2),
        "p99_ms": round(float(np.percentile(ms, 99)), 2),
        "mean_batch": round(float(np.mean(batch)), 2) if batch else None,
        "answers_per_replica": sorted(replicas.values(), reverse=True),
    }


def _engine_args(engine: str) -> list[str]:
    if engine == "uvicorn":
        return []
    kind, _, n = engine.partition(":")
    if kind != "ray" or not n.isdigit() or int(n) < 1:
        from hogcn.cli import UsageError

        raise UsageError(f"--engines: expected uvicorn or ray:N (N ≥ 1), got {engine!r}")
    return ["--engine", "ray", "--replicas", n]


def bench_http(args: argparse.Namespace) -> int:
    import sys

    from hogcn.cli import emit
    from server.launch import serve

    body = _body()
    rows = []
    targets = [("given", None)] if args.url else [(e, _engine_args(e)) for e in args.engines]
    for name, extra in targets:
        if extra is None:
            rows += [{"engine": name} | asyncio.run(_level(args.url, c, args.seconds, body))
                     for c in args.clients]  # fmt: skip
            continue
        started = time.perf_counter()
        with serve(*extra, ready_s=180, stop_s=30, session=bool(extra)) as s:
            ready_s = round(time.perf_counter() - started, 1)
            print(f"{name}: ready after {ready_s} s", file=sys.stderr, flush=True)
            for c in args.clients:
                rows.append({"engine": name, "ready_s": ready_s}
                            | asyncio.run(_level(s.http, c, args.seconds, body)))  # fmt: skip
    lines = [f"{'engine':<10} {'clients':>7} {'req/s':>8} {'p50 ms':>8} {'p99 ms':>8} {'batch':>6} "
             f"{'errors':>6}  per replica"]  # fmt: skip
    for r in rows:
        lines.append(f"{r['engine']:<10} {r['clients']:>7} {r['requests_per_s']:>8} {r['p50_ms']:>8} "
                     f"{r['p99_ms']:>8} {r['mean_batch'] or '-':>6} {r['errors']:>6}  "
                     f"{'/'.join(map(str, r['answers_per_replica'])) or '-'}")  # fmt: skip
    emit({"rows": rows}, as_json=args.json, text="\n".join(lines))
    return 0
