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
    s.set_defaults(run=serve)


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
        from server.app import describe_errors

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
    uvicorn.run(app, host=settings.host, port=settings.port, log_level=args.log_level,
                ws_max_size=settings.max_message_bytes, ws_ping_interval=20)  # fmt: skip
    return 0
