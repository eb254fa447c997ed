"""Micro-batching: windows from concurrent requests and streams go through one forward pass.

An idle batcher dispatches a window at once; windows that arrive while a forward pass runs wait
and go together into the next one (up to `max_batch`). With `max_wait_ms` > 0 it also waits up to
that long after the first window for a fuller batch. The forward pass runs in one worker thread,
so the event loop keeps reading sockets meanwhile. A caller that goes away (its future cancelled)
is skipped; one window that makes the model fail fails alone.
"""

import asyncio
import contextlib
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from model import Prediction, Predictor
from server.metrics import Metrics


@dataclass
class Job:
    human: np.ndarray  # (10, 21, 3) metres, Z up
    keypoints: np.ndarray  # (10, 12, 3)
    object: str
    future: asyncio.Future
    arrived: float = field(default_factory=time.perf_counter)


@dataclass(frozen=True)
class Answer:
    human: np.ndarray  # (10, 21, 3)
    object_keypoints: np.ndarray  # (10, 12, 3)
    delta: np.ndarray  # (10, 6)
    moving: np.ndarray  # (10,)
    queue_ms: float
    batch_size: int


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
        job = Job(human, keypoints, obj, asyncio.get_running_loop().create_future())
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
            try:
                out = await loop.run_in_executor(self._executor, self._forward, batch)
                results: list[Answer | BaseException] = [
                    _answer(out, i, started - job.arrived, len(batch))
                    for i, job in enumerate(batch)
                ]
            except Exception:  # one bad window must not cost the others their answer
                results = []
                for job in batch:
                    try:
                        one = await loop.run_in_executor(self._executor, self._forward, [job])
                        results.append(_answer(one, 0, started - job.arrived, 1))
                    except Exception as e:
                        results.append(e)
            self.metrics.batch_size.observe(len(batch))
            for job, r in zip(batch, results, strict=True):
                if job.future.done():
                    continue
                if isinstance(r, BaseException):
                    job.future.set_exception(r)
                else:
                    self.metrics.queue_time.observe(r.queue_ms / 1e3)
                    job.future.set_result(r)

    def _forward(self, batch: list[Job]) -> Prediction:
        return self.predictor.predict(
            np.stack([j.human for j in batch]),
            np.stack([j.keypoints for j in batch]),
            [j.object for j in batch],
        )


def _answer(p: Prediction, i: int, queue_s: float, batch_size: int) -> Answer:
    return Answer(p.human[i], p.object_keypoints[i], p.delta[i], p.moving[i],
                  queue_s * 1e3, batch_size)  # fmt: skip
