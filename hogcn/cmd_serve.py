"""`hogcn serve`: the prediction service (FastAPI on uvicorn) and, unless --no-viewer, the
viser scene, in one process; or, with `--engine ray`, replicas of the same app on Ray Serve
(server.ray_serve), without the viewer. Flags override `HOGCN_*` environment variables
(server.settings)."""

import argparse
import logging
import signal
import sys
import threading
from pathlib import Path

FLAGS = {  # flag → (settings field, type, help)
    "--host": ("host", str, "address to bind (default 127.0.0.1)"),
    "--port": ("port", int, "HTTP and WebSocket port (default 8000)"),
    "--viewer-port": ("viewer_port", int, "viser scene port (default 8080)"),
    "--method": ("method", str, "method to serve (default hogcn)"),
    "--checkpoint": ("checkpoint", Path, "checkpoint (default: the bundled one)"),
    "--backend": ("backend", str, "auto, onnx or torch"),
    "--max-batch": ("max_batch", int, "largest micro-batch (default 64)"),
    "--max-wait-ms": (
        "max_wait_ms",
        float,
        "wait for a fuller batch (default 0: dispatch at once)",
    ),
    "--max-streams": ("max_streams", int, "open WebSocket streams before 1013 (default 256)"),
    "--api-key": ("api_key", str, "bearer token required by HTTP and WebSocket"),
    "--threads": ("threads", int, "inference threads (default: torch's; ray: one per replica CPU)"),
    "--replicas": ("replicas", int, "ray: replicas, each with its own model (default 2)"),
    "--autoscale": (
        "autoscale",
        str,
        "ray: autoscale between MIN:MAX replicas (overrides --replicas)",
    ),
    "--target-ongoing-requests": (
        "target_ongoing_requests",
        float,
        "ray: requests (open streams included) per replica that autoscaling aims at (default 8)",
    ),
    "--replica-cpus": ("replica_cpus", float, "ray: CPUs reserved per replica (default 1)"),
}


def register(sub) -> None:
    s = sub.add_parser("serve", help="the prediction service (HTTP, WebSocket) and its viewer")
    s.add_argument("--engine", dest="engine", choices=["uvicorn", "ray"], default=None,
                   help="uvicorn (default): one process, with the viewer; ray: replicas on Ray "
                        "Serve behind its HTTP proxy, without the viewer "
                        "(pip install 'hogcn[ray]')")  # fmt: skip
    for flag, (field, kind, text) in FLAGS.items():
        s.add_argument(flag, dest=field, type=kind, default=None, help=text)
    s.add_argument("--ray-address", default=None,
                   help="ray: run on this Ray cluster (`auto`, or HEAD:6379) instead of starting "
                        "a local Ray instance")  # fmt: skip
    s.add_argument("--no-viewer", dest="viewer", action="store_false", default=None,
                   help="do not start the viser scene (--engine ray never starts it)")  # fmt: skip
    s.add_argument("--cors", dest="cors_origins", action="append", default=None,
                   help="allow this browser origin (repeatable); closed by default")  # fmt: skip
    s.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    s.add_argument("--demo", action="store_true",
                   help="also stream the bundled demo takes to the service over WebSocket, in a loop")  # fmt: skip
    s.set_defaults(run=serve)

    v = sub.add_parser(
        "view", help="the viser viewer alone, replaying a dataset with in-process predictions"
    )
    v.add_argument(
        "--data", type=Path, default=None, help="dataset folder (default: the bundled demo takes)"
    )
    v.add_argument("--port", type=int, default=8080, help="viser port (default 8080)")
    v.add_argument("--host", default="0.0.0.0")
    v.add_argument("--method", default="hogcn", help="the method shown first")
    v.add_argument(
        "--no-real", dest="real", action="store_false", help="leave out the released real take"
    )
    v.set_defaults(run=view)

    w = sub.add_parser("window", help="print a POST /predict body: one window of a take")
    w.add_argument("take", type=Path, help="a take (.npz)")
    w.add_argument(
        "--at", type=float, default=1.0, help="start of the window, seconds (default 1.0)"
    )
    w.set_defaults(run=window)

    c = sub.add_parser("stream", help="replay a take to the service as a motion-capture client")
    c.add_argument("take", type=Path, help="a take (.npz, imported or synthetic)")
    c.add_argument(
        "--server", default="ws://127.0.0.1:8000/stream", help="the service's /stream URL"
    )
    c.add_argument("--loops", type=int, default=1, help="times through the take (0: forever)")
    c.add_argument(
        "--fast", action="store_true", help="send as fast as possible, not at the take's rate"
    )
    c.add_argument("--token", default=None, help="API key (bearer token)")
    c.add_argument("--out", type=Path, default=None, help="write every reply here (JSON lines)")
    c.add_argument("--json", action="store_true", help="print one JSON document")
    c.set_defaults(run=stream)


def settings_from(args: argparse.Namespace):
    from pydantic import ValidationError

    from server.settings import Settings

    given = {f: getattr(args, f) for f, *_ in FLAGS.values() if getattr(args, f) is not None}
    for f in ("viewer", "cors_origins", "engine"):
        if getattr(args, f, None) is not None:
            given[f] = getattr(args, f)
    try:
        return Settings(**given)
    except ValidationError as e:
        from server.schemas import describe_errors

        # A value given by flag is named by its flag; one from HOGCN_* by its field.
        flags = {field: flag for flag, (field, *_) in FLAGS.items() if field in given}
        errors = [{**x, "loc": (flags.get(x["loc"][0], x["loc"][0]), *x["loc"][1:])}
                  if x.get("loc") else x for x in e.errors()]  # fmt: skip
        raise ValueError(f"settings: {describe_errors(errors)[0]}") from None


def preflight(settings) -> None:
    """Fail before binding a port when the checkpoint or the descriptor cache is unusable."""
    from descriptors import cache
    from model.methods import parse_method
    from model.predictor import CHECKPOINTS
    from model.runtime import Backend
    from model.train import load_checkpoint

    Backend(settings.backend)
    method = parse_method(settings.method)
    cache.load()
    if method.learned:
        load_checkpoint(settings.checkpoint or CHECKPOINTS / f"{method.value}.pt")


RAY_ONLY = ("--replicas", "--autoscale", "--target-ongoing-requests", "--replica-cpus")


def serve(args: argparse.Namespace) -> int:
    settings = settings_from(args)
    if settings.engine == "ray":
        return serve_on_ray(args, settings)
    given = [f for f in RAY_ONLY if getattr(args, FLAGS[f][0]) is not None]
    if args.ray_address is not None:
        given.append("--ray-address")
    if given:
        from hogcn.cli import UsageError

        raise UsageError(f"{', '.join(given)}: only with --engine ray")

    import uvicorn

    from server.app import create_app

    try:
        preflight(settings)
    except Exception as e:
        print(f"hogcn serve: cannot start: {e}", file=sys.stderr)
        return 1
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(message)s")
    app = create_app(settings)
    if settings.viewer:
        try:
            from viewer.live import attach
        except ImportError:
            logging.getLogger("hogcn.serve").warning("the viewer is not available in this build")
        else:
            attach(app, settings)
    if args.demo:
        start_demo(settings)
    uvicorn.run(app, host=settings.host, port=settings.port, log_level=args.log_level,
                ws_max_size=settings.max_message_bytes, ws_ping_interval=20)  # fmt: skip
    return 0


def serve_on_ray(args: argparse.Namespace, settings) -> int:
    """`hogcn serve --engine ray`: Ray Serve replicas until SIGINT or SIGTERM, then shut down."""
    from hogcn.cli import UsageError

    if args.demo:
        raise UsageError("--demo draws in the viewer, which --engine ray does not start")
    stop = _RaySignals()
    try:
        return _serve_on_ray(args, settings, stop)
    finally:
        stop.restore()


def _serve_on_ray(args: argparse.Namespace, settings, stop: "_RaySignals") -> int:
    import os

    from hogcn.cli import UsageError

    try:
        from server import ray_serve
    except ImportError as e:
        missing = (e.name or "").partition(".")[0]
        if missing in ("capture", "descriptors", "model", "server", "viewer", "hogcn"):
            raise
        what = "which is not installed" if missing == "ray" else f"and {missing or e} is missing"
        raise UsageError(
            f"--engine ray needs Ray Serve, {what}: pip install 'hogcn[ray]'"
        ) from None
    try:
        preflight(settings)
    except Exception as e:
        print(f"hogcn serve: cannot start: {e}", file=sys.stderr)
        return 1
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(message)s")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no reports leave the machine unasked
    if stop.requested.is_set():
        return 0
    try:
        started = ray_serve.start(settings, address=args.ray_address, log_level=args.log_level,
                                  on_connected=stop.connected)  # fmt: skip
    except KeyboardInterrupt:
        print("hogcn serve: stopped while starting", file=sys.stderr)
        return 0
    except Exception as e:
        print(f"hogcn serve: cannot start on Ray: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    stop.serving = True
    span = settings.autoscale_range
    replicas = f"{span[0]} to {span[1]} replicas" if span else f"{settings.replicas} replicas"
    print(f"hogcn serve: {replicas} on Ray Serve, listening on {started.url} (ready after "
          f"{started.seconds:.1f} s; Ctrl-C to stop)", file=sys.stderr, flush=True)  # fmt: skip
    try:
        while not stop.requested.wait(0.5):
            pass
    finally:
        ray_serve.stop(started)
    return 0


class _RaySignals:
    """SIGINT and SIGTERM under --engine ray. Until ray.init returns, a signal is noted and acted
    on then (a half-started Ray instance leaves processes behind); while Serve starts, it abandons
    the start (ray_serve.start undoes it); once serving, it stops cleanly. Taken even where SIGINT
    came ignored (a background job), as uvicorn does, and taken back from ray.init, whose own
    SIGTERM handler would end the process."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested = threading.Event()
        self.ray_up = self.serving = False
        self.previous = {sig: signal.signal(sig, self) for sig in self.SIGNALS}

    def __call__(self, signum, frame) -> None:
        self.requested.set()
        if self.ray_up and not self.serving:
            raise KeyboardInterrupt

    def connected(self) -> None:
        for sig in self.SIGNALS:
            signal.signal(sig, self)
        self.ray_up = True
        if self.requested.is_set():
            raise KeyboardInterrupt

    def restore(self) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)


DEMO = Path(__file__).resolve().parents[1] / "capture" / "demo"


def start_demo(settings) -> None:
    """A thread that waits for the service and streams the demo takes to it, forever."""
    import asyncio
    import threading

    from capture.take import load
    from server.client import replay
    from server.launch import wait_ready

    takes = [load(p) for p in sorted(DEMO.glob("*.npz"))]
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "::") else settings.host
    base = f"{host}:{settings.port}"
    log = logging.getLogger("hogcn.demo")

    def run() -> None:
        wait_ready(f"http://{base}", timeout=600)
        log.info("demo: streaming %d takes to ws://%s/stream", len(takes), base)
        while True:
            for take in takes:
                try:
                    asyncio.run(replay(take, f"ws://{base}/stream", token=settings.api_key, loops=3,
                                       keep_replies=False))  # fmt: skip
                except Exception as e:  # the service restarting, a full server: try again
                    log.warning("demo stream: %s", e)
                    import time

                    time.sleep(1.0)

    threading.Thread(target=run, name="hogcn-demo", daemon=True).start()


def stream(args: argparse.Namespace) -> int:
    import asyncio
    import json

    from capture.take import load
    from hogcn.cli import emit
    from server.client import replay

    take = load(args.take)
    out = open(args.out, "w") if args.out else None  # noqa: SIM115
    try:
        result = asyncio.run(replay(take, args.server, realtime=not args.fast, loops=args.loops,
                                    token=args.token,
                                    on_reply=(lambda r: out.write(json.dumps(r) + "\n")) if out else None,
                                    keep_replies=True))  # fmt: skip
    finally:
        if out:
            out.close()
    doc = result.summary() | {"take": str(args.take), "server": args.server}
    emit(doc, as_json=args.json, text="\n".join(f"{k}: {v}" for k, v in doc.items()))
    return 0


def view(args: argparse.Namespace) -> int:
    import time

    from viewer.replay import Replay, load_takes

    takes = load_takes(args.data if args.data is not None else DEMO, real=args.real)
    replay = Replay(takes, args.port, args.host, method=args.method)
    print(
        f"hogcn view: {len(takes)} takes on http://localhost:{args.port} (Ctrl-C to stop)",
        file=sys.stderr,
    )
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        replay.close()
    return 0


def window(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from capture.take import load
    from capture.windows import OBSERVED, take_windows

    take = load(args.take)
    w = take_windows(take)
    if not w:
        raise ValueError(f"{args.take} has no window with an object")
    i = int(np.argmin(np.abs(w["start_s"] - args.at)))
    body = {"object": take.meta.object, "human": np.round(w["human"][i, :OBSERVED].astype(float), 5).tolist(),
            "object_keypoints": np.round(w["keypoints"][i, :OBSERVED].astype(float), 5).tolist()}  # fmt: skip
    print(json.dumps(body))
    return 0
