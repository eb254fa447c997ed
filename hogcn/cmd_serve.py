"""`hogcn serve`: the prediction service (FastAPI on uvicorn) and, unless --no-viewer, the
viser scene, in one process. Flags override `HOGCN_*` environment variables (server.settings)."""

import argparse
import logging
import sys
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
    "--threads": ("threads", int, "inference threads (default: torch's)"),
}


def register(sub) -> None:
    s = sub.add_parser("serve", help="the prediction service (HTTP, WebSocket) and its viewer")
    for flag, (field, kind, text) in FLAGS.items():
        s.add_argument(flag, dest=field, type=kind, default=None, help=text)
    s.add_argument("--no-viewer", dest="viewer", action="store_false", default=None,
                   help="do not start the viser scene")  # fmt: skip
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
    for f in ("viewer", "cors_origins"):
        if getattr(args, f, None) is not None:
            given[f] = getattr(args, f)
    try:
        return Settings(**given)
    except ValidationError as e:
        from server.schemas import describe_errors

        raise ValueError(f"settings: {describe_errors(list(e.errors()))[0]}") from None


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


def serve(args: argparse.Namespace) -> int:
    import uvicorn

    from server.app import create_app

    settings = settings_from(args)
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
