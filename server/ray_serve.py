"""Scale-out on Ray Serve: replicas of the same app (server.app.create_app), each with its own
model, behind Ray's HTTP proxy. What `hogcn serve --engine ray` runs; needs `hogcn[ray]`.

    started = start(settings)           # a local Ray instance, Serve's proxy on host:port, replicas
    ...                                 # serving at started.url
    stop(started)                       # Serve and Ray shut down

Per replica (one Ray actor process): the app is built in the replica (`ReplicaApp`), its lifespan
loads the checkpoint and the descriptor cache and warms up, exactly as under uvicorn, but
returns only once that is done, so Ray routes no request to a replica that is still loading (at
start, or when autoscaling adds one); /health/ready therefore answers 200 from every replica it
reaches. Windows from concurrent requests and streams inside a replica go through one
`@serve.batch` method (`ServeBatcher`) into the same forward pass as the MicroBatcher's.
Across replicas Ray's router spreads requests; a WebSocket stream is one connection and stays on
the replica that accepted it, with its resampler state. Every HTTP answer carries `X-Replica`.
"""

import asyncio
import logging
import math
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import ray
from fastapi import FastAPI
from ray import serve
from ray.serve import Application

from model import Predictor
from server.app import create_app
from server.batcher import Answer, Job, forward
from server.metrics import Metrics
from server.settings import Settings

APP = "hogcn"  # the Serve application's name


class ServeBatcher:
    """The Service's batcher inside a replica (a server.batcher.Batcher): `@serve.batch` gathers
    the windows of concurrent requests and streams, up to `max_batch` and waiting at most
    `max_wait_ms` for a fuller batch, like the MicroBatcher; the forward pass runs in one worker
    thread so that the replica's event loop keeps serving meanwhile.

    `@serve.batch` keeps one queue per decorated method and process, so its limits are set here
    on the method; a replica holds one Service, hence one ServeBatcher.
    """

    def __init__(
        self, predictor: Predictor, metrics: Metrics, max_batch: int = 64, max_wait_ms: float = 0.0
    ) -> None:
        self.predictor, self.metrics = predictor, metrics
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="hogcn-forward")
        self._forward.set_max_batch_size(max_batch)
        self._forward.set_batch_wait_timeout_s(max_wait_ms / 1e3)

    def start(self) -> None:
        pass  # Serve starts its batching task with the first window

    async def stop(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)

    async def submit(self, human: np.ndarray, keypoints: np.ndarray, obj: str) -> Answer:
        result = await self._forward(Job(human, keypoints, obj))
        if isinstance(result, Exception):  # this window alone failed (server.batcher.forward)
            raise result
        return result

    @serve.batch(max_batch_size=64, batch_wait_timeout_s=0.0)
    async def _forward(self, jobs: list[Job]) -> list[Answer | Exception]:
        started = time.perf_counter()
        results = await asyncio.get_running_loop().run_in_executor(
            self._executor, forward, self.predictor, jobs, started
        )
        self.metrics.batch_size.observe(len(jobs))
        for r in results:
            if isinstance(r, Answer):
                self.metrics.queue_time.observe(r.queue_ms / 1e3)
        return results


class ReplicaApp:
    """The ASGI app of one replica: create_app(settings) with a ServeBatcher, built in the replica.

    serve.ingress pickles the app it is given and each replica unpickles its own copy. A built
    FastAPI app cannot travel (its metrics registry holds locks), and should not (each replica
    loads its own model), so what travels is this object with the settings, and the app is built
    at its first ASGI event, the lifespan's startup. HTTP answers get `X-Replica`, the replica's
    id, so a client (or a test) can tell which replica answered.
    """

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self._app: FastAPI | None = None
        self._replica = b""

    async def __call__(self, scope, receive, send) -> None:
        if self._app is None:
            self._app = create_app(self.settings, batcher=ServeBatcher, load_before_serving=True)
            self._replica = serve.get_replica_context().replica_tag.encode()
        if scope["type"] != "http":
            return await self._app(scope, receive, send)

        async def tagged(message) -> None:
            if message["type"] == "http.response.start":
                headers = [*message.get("headers", ()), (b"x-replica", self._replica)]
                message = {**message, "headers": headers}
            await send(message)

        await self._app(scope, receive, tagged)


class Replica:
    """A replica of the service: its routes are the app's (ReplicaApp), nothing is added here."""


def application(settings: Settings) -> Application:
    """The Serve application: `settings.replicas` replicas, or autoscaling over
    `settings.autoscale`, each reserving `settings.replica_cpus` of Ray's CPUs."""
    per_replica = settings.model_copy(
        update={
            "viewer": False,  # the viewer draws in one process; replicas do not start it
            # One inference thread per reserved CPU: replicas sharing a node do not oversubscribe.
            "threads": settings.threads or max(1, math.floor(settings.replica_cpus)),
        }
    )
    scaling: dict = {"num_replicas": settings.replicas}
    if (span := settings.autoscale_range) is not None:
        # At least one replica from the start, so that `start` returns with a model loaded.
        scaling = {"autoscaling_config": {"min_replicas": span[0], "max_replicas": span[1],
                   "initial_replicas": max(span[0], 1),
                   "target_ongoing_requests": settings.target_ongoing_requests}}  # fmt: skip
    deployment = serve.deployment(
        serve.ingress(ReplicaApp(per_replica))(Replica),
        name="hogcn",
        ray_actor_options={"num_cpus": settings.replica_cpus},
        # Every open stream is an ongoing request for as long as it lasts: let the app's own
        # limits (max_streams, 1013) decide, and leave room for a full batch of HTTP requests.
        max_ongoing_requests=settings.max_streams + settings.max_batch,
        **scaling,
    )
    return deployment.bind()


@dataclass(frozen=True)
class Started:
    """A running Serve application. `local`: the Ray instance is this process's own (shut it down
    when done), else a cluster it connected to (only the application is deleted)."""

    url: str
    local: bool
    seconds: float  # from ray.init to every replica loaded and warm


def start(
    settings: Settings,
    *,
    address: str | None = None,
    log_level: str = "warning",
    on_connected: Callable[[], None] | None = None,
) -> Started:
    """Start Ray (local, with just enough CPUs for the replicas, no dashboard) or connect to the
    cluster at `address`, start Serve's proxy on settings.host:port and run the application.
    Returns once every replica is loaded; raises if the application does not start, after
    undoing what it started. `on_connected` runs once Ray is up: ray.init installs its own
    SIGTERM handlers, and a caller that handles signals takes them back there."""
    t0 = time.perf_counter()
    level = log_level.upper()
    options: dict = dict(include_dashboard=False, log_to_driver=False, logging_level=level)
    if address is None:
        # "local": a new instance even where a cluster runs on this machine (ray.init would join
        # it). Bounded: Ray would otherwise take every core of the machine as its own.
        options["num_cpus"] = max(1, math.ceil(settings.max_replicas * settings.replica_cpus))
    logs = {"log_level": level, "enable_access_log": logging.getLevelName(level) <= logging.INFO}
    try:
        ray.init(address=address or "local", **options)
        logging.getLogger("ray.serve").setLevel(level)  # Serve's driver-side messages
        if on_connected is not None:
            on_connected()
        serve.start(http_options={"host": settings.host, "port": settings.port},
                    logging_config=logs)  # fmt: skip
        serve.run(application(settings), name=APP, route_prefix="/", logging_config=logs)
    except BaseException:
        stop(Started("", address is None, 0.0))
        raise
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "::") else settings.host
    return Started(f"http://{host}:{settings.port}", address is None, time.perf_counter() - t0)


def stop(started: Started) -> None:
    """Undo `start`: Serve and the local Ray instance shut down, or the application deleted from
    the cluster."""
    try:
        if not ray.is_initialized():
            pass  # ray.init was interrupted: ray.shutdown still ends what it had started
        elif started.local:
            serve.shutdown()
        else:
            serve.delete(APP)
    finally:
        ray.shutdown()
