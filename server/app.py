"""The FastAPI app: HO-GCN in memory behind POST /predict, POST /predict/batch and WS /stream.

    app = create_app(Settings(...))          # what `hogcn serve` runs on uvicorn

At startup (lifespan) the model and the descriptor cache load in the background and the model is
warmed up; /health/ready answers 503 until then, /health/live at once. Every window, from HTTP or
a stream, goes through one batcher: server.batcher's MicroBatcher, or another `Batcher` given to
create_app (server.ray_serve gives each Ray Serve replica one built on `@serve.batch`).
"""

import asyncio
import contextlib
import hashlib
import json
import logging
import time
from pathlib import Path

import numpy as np
from fastapi import Depends, FastAPI, HTTPException, Request, WebSocket
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import JSONResponse, Response

from capture.objects import Category
from model import Predictor
from server import schemas
from server.batcher import Answer, Batcher, BatcherFactory, MicroBatcher
from server.convert import delta_from_model, from_model, to_model
from server.metrics import Metrics
from server.schemas import describe_errors, dumps
from server.settings import Settings

log = logging.getLogger("hogcn.server")
VERSION = "0.1.0"


class Service:
    """What the app holds in memory: settings, the predictor, the batcher, the open streams."""

    def __init__(
        self,
        settings: Settings,
        predictor: Predictor | None = None,
        batcher: BatcherFactory = MicroBatcher,
    ) -> None:
        self.settings = settings
        self.metrics = Metrics()
        self.predictor = predictor
        self.make_batcher = batcher
        self.batcher: Batcher | None = None
        self.descriptors = None
        self.model_info: schemas.ModelInfo | None = None
        self.ready = False
        self.failure: str | None = None
        self.streams: dict[int, object] = {}
        self._next_stream = 0
        self.listeners: list = []  # callables(event: dict), e.g. the viewer

    def load(self) -> None:
        """Blocking: load the model and descriptors, warm up. Raises with a clear message."""
        from descriptors import cache

        s = self.settings
        self.descriptors = cache.load()
        if self.predictor is None:
            self.predictor = Predictor.load(
                s.method, s.checkpoint, backend=s.backend, threads=s.threads
            )
        self.model_info = schemas.ModelInfo(
            name=self.predictor.method.value,
            version=_version(self.predictor),
            backend=self.predictor.backend,
        )
        rng = np.random.default_rng(0)
        for n in sorted({1, 2, 8, s.max_batch}):
            human = rng.normal(0, 0.3, (n, 10, 21, 3)) + np.array([0.0, 0.0, 1.0])
            self.predictor.predict(
                human, human[:, :, :12] + np.array([0.5, 0.0, -0.5]), ["box"] * n
            )

    async def start(self) -> None:
        try:
            await asyncio.to_thread(self.load)
        except Exception as e:
            self.failure = f"{type(e).__name__}: {e}"
            log.error("the model did not load: %s", self.failure)
            return
        s = self.settings
        self.batcher = self.make_batcher(self.predictor, self.metrics, s.max_batch, s.max_wait_ms)
        self.batcher.start()
        self.ready = True
        log.info("ready: %s %s (%s)", self.model_info.name, self.model_info.version,
                 self.model_info.backend)  # fmt: skip

    async def stop(self) -> None:
        self.ready = False
        if self.batcher is not None:
            await self.batcher.stop()

    def open_stream(self, session) -> int | None:
        if len(self.streams) >= self.settings.max_streams:
            return None
        self._next_stream += 1
        self.streams[self._next_stream] = session
        self.metrics.streams.set(len(self.streams))
        return self._next_stream

    def close_stream(self, stream_id: int) -> None:
        self.streams.pop(stream_id, None)
        self.metrics.streams.set(len(self.streams))
        self.publish({"type": "closed", "stream": stream_id})

    def publish(self, event: dict) -> None:
        for listener in list(self.listeners):
            try:
                listener(event)
            except Exception:  # a listener's fault never reaches a client
                log.exception("listener failed")

    async def predict(
        self,
        human: np.ndarray,
        keypoints: np.ndarray,
        obj: str,
        arrived: float,
        up: str,
        units: str,
    ) -> dict:
        """One window in model units → a prediction body in the caller's units."""
        if not self.ready:
            raise NotReadyError(self.failure)
        answer = await self.batcher.submit(human, keypoints, obj)
        body = prediction_body(answer, up, units, self.model_info, arrived)
        self.metrics.predictions.inc()
        self.metrics.latency.observe(body["latency_ms"] / 1e3)
        return body


class NotReadyError(Exception):
    pass


def _version(p: Predictor) -> str:
    path = p.info.get("checkpoint")
    if not path:
        return "baseline"
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]
    return f"{digest}-epoch{p.info.get('epoch')}"


def prediction_body(
    a: Answer, up: str, units: str, info: schemas.ModelInfo, arrived: float
) -> dict:
    digits = 6 if units == "m" else 3
    human = from_model(a.human, up, units)
    kp = from_model(a.object_keypoints, up, units)
    delta = delta_from_model(a.delta, up, units)
    if not (np.isfinite(human).all() and np.isfinite(kp).all() and np.isfinite(delta).all()):
        raise ValueError("the model's prediction for this window is not finite")
    return {  # numpy arrays: `dumps` writes them (orjson)
        "human": np.round(human, digits),
        "object_keypoints": np.round(kp, digits),
        "delta": np.round(delta, 6),
        "moving": np.round(np.asarray(a.moving, dtype=np.float64), 4),
        "model": info.model_dump(),
        "latency_ms": round((time.perf_counter() - arrived) * 1e3, 3),
        "queue_ms": round(a.queue_ms, 3),
        "batch_size": a.batch_size,
    }


class FastJSON(Response):
    media_type = "application/json"

    def render(self, content) -> bytes:
        return dumps(content)


def window_arrays(w: schemas.Window, up: str, units: str) -> tuple[np.ndarray, np.ndarray]:
    return to_model(np.asarray(w.human), up, units), to_model(
        np.asarray(w.object_keypoints), up, units
    )


class BodyLimit:
    """Pure ASGI middleware: a request body over `limit` bytes gets 413, read or declared."""

    def __init__(self, app, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            return await _too_large(send, self.limit, int(declared))
        if declared is not None:
            return await self.app(scope, receive, send)
        # No declared length (chunked): read the body up to the limit, then replay it.
        parts, seen, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                return
            parts.append(message.get("body", b""))
            seen += len(parts[-1])
            if seen > self.limit:
                return await _too_large(send, self.limit, seen)
            more = message.get("more_body", False)
        replayed = False

        async def replay():
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": b"".join(parts), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


async def _too_large(send, limit: int, size: int) -> None:
    body = json.dumps({"detail": f"body: {size} bytes is over the limit of {limit} bytes"}).encode()
    await send({"type": "http.response.start", "status": 413,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode())]})  # fmt: skip
    await send({"type": "http.response.body", "body": body})


def create_app(
    settings: Settings | None = None,
    predictor: Predictor | None = None,
    *,
    batcher: BatcherFactory = MicroBatcher,
    load_before_serving: bool = False,
) -> FastAPI:
    """The app. `load_before_serving`: the lifespan's startup returns only once the model is
    loaded and warm, and fails if it does not load (under Ray Serve a replica gets requests only
    after its startup; uvicorn instead binds at once and /health/ready says when)."""
    settings = settings or Settings()
    service = Service(settings, predictor, batcher)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        loading = asyncio.create_task(service.start())
        if load_before_serving:
            await loading
            if not service.ready:
                raise RuntimeError(_not_ready_text(service))
        yield
        loading.cancel()
        await service.stop()

    app = FastAPI(
        title="HO-GCN prediction service",
        version=VERSION,
        description=STREAM_DOC,
        lifespan=lifespan,
        responses={code: {"model": schemas.ErrorBody} for code in (401, 413, 422, 503)},
    )
    app.state.service = service
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST"],
            allow_headers=["Authorization", "Content-Type"],
        )
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    m = service.metrics

    async def authorised(request: Request) -> None:
        if (
            settings.api_key
            and request.headers.get("authorization") != f"Bearer {settings.api_key}"
        ):
            m.errors.labels("auth").inc()
            raise HTTPException(401, "Authorization: a bearer token is required and must match")

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError):
        m.errors.labels("validation").inc()
        detail, errors = describe_errors(list(exc.errors()))
        return JSONResponse({"detail": detail, "errors": errors}, status_code=422)

    @app.exception_handler(NotReadyError)
    async def not_ready(request: Request, exc: NotReadyError):
        m.errors.labels("not_ready").inc()
        return JSONResponse({"detail": _not_ready_text(service)}, status_code=503)

    @app.exception_handler(Exception)
    async def internal(request: Request, exc: Exception):
        m.errors.labels("internal").inc()
        log.exception("internal error on %s", request.url.path)
        return JSONResponse({"detail": f"internal error: {type(exc).__name__}"}, status_code=500)

    async def one(w: schemas.Window, arrived: float) -> dict:
        human, kp = window_arrays(w, w.up_axis, w.units)
        try:
            return await service.predict(human, kp, w.object, arrived, w.up_axis, w.units)
        except ValueError as e:
            m.errors.labels("prediction").inc()
            raise HTTPException(422, f"window: {e}") from None

    @app.post("/predict", response_model=schemas.Prediction, dependencies=[Depends(authorised)])
    async def predict(window: schemas.Window):
        """One window → the next 10 frames of the human and the object."""
        arrived = time.perf_counter()
        m.requests.labels("predict").inc()
        return FastJSON(await one(window, arrived))

    @app.post(
        "/predict/batch",
        response_model=schemas.BatchPrediction,
        dependencies=[Depends(authorised)],
        description=f"Up to `max_batch_windows` windows ({settings.max_batch_windows} here); "
        "more get 413.",
    )
    async def predict_batch(batch: schemas.BatchRequest):
        arrived = time.perf_counter()
        m.requests.labels("predict_batch").inc()
        if len(batch.windows) > settings.max_batch_windows:
            m.errors.labels("too_large").inc()
            raise HTTPException(
                413,
                f"windows: {len(batch.windows)} is over the limit of {settings.max_batch_windows}",
            )
        bodies = await asyncio.gather(*(one(w, arrived) for w in batch.windows))
        return FastJSON({"predictions": list(bodies)})

    @app.get("/health/live")
    async def live():
        return {"status": "live"}

    @app.get("/health/ready", responses={503: {"model": schemas.ErrorBody}})
    async def ready():
        if not service.ready:
            return JSONResponse({"detail": _not_ready_text(service)}, status_code=503)
        return {"status": "ready", "model": service.model_info.model_dump(),
                "streams": len(service.streams)}  # fmt: skip

    @app.get("/models", dependencies=[Depends(authorised)])
    async def models():
        if not service.ready:
            raise NotReadyError(service.failure)
        p = service.predictor
        return {"models": [service.model_info.model_dump() | {
            "checkpoint": p.info.get("checkpoint"), "epoch": p.info.get("epoch"),
            "data_hash": p.info.get("data_hash"), "descriptor_hash": p.info.get("descriptor_hash"),
            "val_metrics": p.info.get("val_metrics")}]}  # fmt: skip

    @app.get("/descriptors/{category}", dependencies=[Depends(authorised)])
    async def descriptor(category: str):
        if not service.ready:
            raise NotReadyError(service.failure)
        try:
            c = Category(category)
        except ValueError:
            m.errors.labels("not_found").inc()
            raise HTTPException(
                404,
                f"category {category!r} is unknown; known: {', '.join(c.value for c in Category)}",
            ) from None
        return {"category": c.value, "hash": service.descriptors.hash, "shape": [12, 5, 6],
                "layout": "keypoint × direction (forward, backward, left, right, up) × "
                          "Δ (tx, ty, tz in m; rx, ry, rz in rad)",
                "values": np.round(service.descriptors[c], 7).tolist()}  # fmt: skip

    @app.get("/metrics", dependencies=[Depends(authorised)])
    async def metrics():
        return Response(m.render(), media_type="text/plain; version=0.0.4")

    @app.websocket("/stream")
    async def stream(ws: WebSocket):
        from server.stream import StreamSession

        await StreamSession(service, ws).run()

    def openapi():
        if app.openapi_schema:
            return app.openapi_schema
        from fastapi.openapi.utils import get_openapi

        doc = get_openapi(title=app.title, version=app.version, description=app.description,
                          routes=app.routes)  # fmt: skip
        comps = doc.setdefault("components", {}).setdefault("schemas", {})
        for model in schemas.WEBSOCKET_SCHEMAS:
            js = model.model_json_schema(ref_template="#/components/schemas/{model}")
            for name, sub in js.pop("$defs", {}).items():
                comps.setdefault(name, sub)
            comps[model.__name__] = js
        app.openapi_schema = doc
        return doc

    app.openapi = openapi
    return app


def _not_ready_text(service: Service) -> str:
    if service.failure:
        return f"the model failed to load: {service.failure}"
    return "the model is loading and warming up"


STREAM_DOC = """Predicts the next second of a person manipulating a large object (HO-GCN).

**WebSocket `/stream`**: send `Hello` first (object, `up_axis`, `units`, `rate_hz`); the server
answers `Ready`. Then send `WindowMessage`s (whole 10-frame windows, `seq` echoed) or
`FrameMessage`s at capture rate (null for lost joints); each completed 10 Hz window is answered
by a `StreamPrediction`, a bad message by a `StreamError` (the stream stays open). Close codes:
1008 protocol abuse (no hello, repeated bad messages, wrong API key), 1009 a message over
`max_message_bytes`, 1013 the server is at its stream limit or not ready. With an API key set,
send `Authorization: Bearer KEY` or `?token=KEY`. The message schemas are in components.
"""
