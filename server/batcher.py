"""Micro-batching: windows from concurrent requests and streams go through one forward pass.

An idle batcher dispatches a window at once; windows that arrive while a forward pass runs wait
and go together into the next one (up to `max_batch`). With `max_wait_ms` > 0 it also waits up to
that long after the first window for a fuller batch. The forward pass runs in one worker thread,
so the event loop keeps reading sockets meanwhile. A caller that goes away (its future cancelled)
is skipped; one window that makes the model fail fails alone (`forward`).

The Service takes any `Batcher`; under Ray Serve each replica uses `server.ray_serve.ServeBatcher`,
where `@serve.batch` does the gathering and `forward` the same forward pass.
"""

import asyncio
import contextlib
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from model import Prediction, Predictor
from server.metrics import Metrics


@dataclass
class Job:
    human: np.ndarray  # (10, 21, 3) metres, Z up
    keypoints: np.ndarray  # (10, 12, 3)
    object: str
    future: asyncio.Future | None = None  # MicroBatcher's; @serve.batch keeps its own
    arrived: float = field(default_factory=time.perf_counter)


@dataclass(frozen=True)
class Answer:
    human: np.ndarray  # (10, 21, 3)
    object_keypoints: np.ndarray  # (10, 12, 3)
    delta: np.ndarray  # (10, 6)
    moving: np.ndarray  # (10,)
    queue_ms: float
    batch_size: int


class Batcher(Protocol):
    """What the Service needs from a batcher: one window in, its answer out, batched inside."""

    def start(self) -> None: ...

    async def stop(self) -> None: ...

    async def submit(self, human: np.ndarray, keypoints: np.ndarray, obj: str) -> Answer: ...


# How the Service builds its batcher once the model is loaded: (predictor, metrics, max_batch,
# max_wait_ms) → Batcher. MicroBatcher itself is one.
BatcherFactory = Callable[[Predictor, Metrics, int, float], Batcher]


class MicroBatcher:
    def __init__(
        self, predictor: Predictor, metrics: Metrics, max_batch: int = 64, max_wait_ms: float = 0.0
    ) -> None:
        self.predictor, self.metrics = predictor, metrics
        self.max_batch, self.max_wait = max_batch, max_wait_ms / 1e3
        self._queue: deque[Job] = deque()
        self._wake = asyncio.Event()
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="hogcn-forward")
        self._task: asyncio.Task | None = None

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name="hogcn-batcher")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        for job in self._queue:
            if not job.future.done():
                job.future.set_exception(RuntimeError("the service is shutting down"))
        self._executor.shutdown(wait=False, cancel_futures=True)

    @property
    def waiting(self) -> int:
        return len(self._queue)

    async def submit(self, human: np.ndarray, keypoints: np.ndarray, obj: str) -> Answer:
        job = Job(human, keypoints, obj, future=asyncio.get_running_loop().create_future())
        self._queue.append(job)
        self._wake.set()
        return await job.future

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            while not self._queue:
                self._wake.clear()
                await self._wake.wait()
            if self.max_wait > 0 and len(self._queue) < self.max_batch:
                deadline = self._queue[0].arrived + self.max_wait
                while len(self._queue) < self.max_batch and time.perf_counter() < deadline:
                    self._wake.clear()
                    try:
                        await asyncio.wait_for(self._wake.wait(), deadline - time.perf_counter())
                    except TimeoutError:
                        break
            batch: list[Job] = []
            while self._queue and len(batch) < self.max_batch:
                job = self._queue.popleft()
                if not job.future.done():  # a caller that left is not predicted for
                    batch.append(job)
            if not batch:
                continue
            started = time.perf_counter()
            results = await loop.run_in_executor(
                self._executor, forward, self.predictor, batch, started
            )
            self.metrics.batch_size.observe(len(batch))
            for job, r in zip(batch, results, strict=True):
                if job.future.done():
                    continue
                if isinstance(r, Exception):
                    job.future.set_exception(r)
                else:
                    self.metrics.queue_time.observe(r.queue_ms / 1e3)
                    job.future.set_result(r)


def forward(predictor: Predictor, jobs: Sequence[Job], started: float) -> list[Answer | Exception]:
    """Blocking: one forward pass over the jobs' windows, an answer (or its error) per job.

    If the batch fails, each window is predicted alone, so one bad window fails alone and costs
    the others nothing. `started`: when the batch left the queue (perf_counter seconds).
    """
    try:
        out = _predict(predictor, jobs)
        return [_answer(out, i, started - j.arrived, len(jobs)) for i, j in enumerate(jobs)]
    except Exception:
        results: list[Answer | Exception] = []
        for j in jobs:
            try:
                results.append(_answer(_predict(predictor, [j]), 0, started - j.arrived, 1))
            except Exception as e:
                results.append(e)
        return results


def _predict(predictor: Predictor, jobs: Sequence[Job]) -> Prediction:
    return predictor.predict(
        np.stack([j.human for j in jobs]),
        np.stack([j.keypoints for j in jobs]),
        [j.object for j in jobs],
    )


def _answer(p: Prediction, i: int, queue_s: float, batch_size: int) -> Answer:
    return Answer(p.human[i], p.object_keypoints[i], p.delta[i], p.moving[i],
                  queue_s * 1e3, batch_size)  # fmt: skip
