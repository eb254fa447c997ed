"""Capture-rate frames → 10 Hz windows, for streams that send single frames.

Frames arrive at the capture's rate (Motive: 120 Hz) with their time. A 10 Hz sample at time s is
made as soon as a frame at or after s arrives, by linear interpolation, point by point, between
the frames on either side of s. A joint or keypoint the capture lost (NaN) is filled from the
nearest frames that hold it when they are at most `gap_max_s` apart; when no later frame holds it
yet, the last position is held for up to `gap_max_s`. Filled samples are counted (the reply's
`interpolated`); a point missing for longer makes the sample, and every window holding it, a gap.
After a pause in the stream longer than `gap_max_s` the 10 Hz grid restarts at the next frame.
"""

from bisect import bisect_right
from collections import deque
from dataclasses import dataclass

import numpy as np

SAMPLE_S = 0.1
WINDOW = 10


@dataclass(frozen=True)
class StreamWindow:
    points: np.ndarray  # (10, P, 3): the window's samples, NaN nowhere unless `gap`
    times: np.ndarray  # (10,) sample times, seconds
    interpolated: int  # point samples filled across a gap
    gap: bool  # some point was missing for longer than gap_max_s
    frame: int  # the frame that completed the window


class OrderError(ValueError):
    """A frame that does not follow the previous one in time or id."""


class Resampler:
    def __init__(self, points: int, gap_max_s: float = 0.25, keep_s: float = 1.0) -> None:
        self.points, self.gap_max = points, gap_max_s
        self.keep = max(keep_s, gap_max_s + 2 * SAMPLE_S)
        self.times: deque[float] = deque()
        self.frames: deque[np.ndarray] = deque()  # (P, 3) with NaN
        self.samples: deque[tuple[np.ndarray, float, int, bool]] = deque(maxlen=WINDOW)
        self.next_t: float | None = None
        self.last_frame: int | None = None

    def push(self, frame: int, t: float, points: np.ndarray) -> list[StreamWindow]:
        """Add one frame (P, 3), NaN where lost; returns the windows it completes (oldest
        first; usually none or one). Raises OrderError for a frame out of order."""
        if self.times and t <= self.times[-1]:
            raise OrderError(
                f"frame {frame} at t={t:.4f} s does not follow frame {self.last_frame} at "
                f"t={self.times[-1]:.4f} s"
            )
        if self.last_frame is not None and frame <= self.last_frame:
            raise OrderError(f"frame id {frame} does not follow frame id {self.last_frame}")
        points = np.asarray(points, dtype=np.float64).reshape(self.points, 3)
        self.times.append(t)
        self.frames.append(points)
        self.last_frame = frame
        if self.next_t is None:
            self.next_t = t
        # After a pause longer than the longest gap, the grid restarts at this frame: no window
        # reaches back across the pause.
        if len(self.times) > 1 and t - self.times[-2] > self.gap_max:
            self.samples.clear()
            self.next_t = t
        out = []
        while self.next_t <= t + 1e-9:
            self.samples.append(self._sample(self.next_t))
            self.next_t += SAMPLE_S
            if len(self.samples) == WINDOW:
                out.append(self._window(frame))
        while len(self.times) > 2 and self.times[1] < t - self.keep:
            self.times.popleft()
            self.frames.popleft()
        return out

    def _sample(self, s: float) -> tuple[np.ndarray, float, int, bool]:
        times = np.fromiter(self.times, float, len(self.times))
        frames = np.stack(self.frames)  # (F, P, 3)
        valid = ~np.isnan(frames).any(-1)  # (F, P)
        i = bisect_right(self.times, s + 1e-9) - 1  # last frame at or before s
        P = self.points
        before = np.full(P, -1)
        seen = valid[: i + 1]
        if len(seen):
            last = len(seen) - 1 - np.argmax(seen[::-1], axis=0)
            before = np.where(seen.any(0), last, -1)
        after = np.full(P, -1)
        later = valid[i + 1 :]
        if len(later):
            after = np.where(later.any(0), i + 1 + np.argmax(later, axis=0), -1)
        at_frame = (before == i) & np.isclose(times[max(i, 0)], s)
        out = np.full((P, 3), np.nan)
        filled, gap = 0, False
        for p in range(P):
            b, a = before[p], after[p]
            if at_frame[p]:
                out[p] = frames[i, p]
                continue
            if b >= 0 and a >= 0:
                tb, ta = times[b], times[a]
                if ta - tb > self.gap_max:
                    gap = True
                    continue
                w = (s - tb) / (ta - tb)
                out[p] = (1 - w) * frames[b, p] + w * frames[a, p]
                filled += int(b != i or a != i + 1)
            elif b >= 0 and s - times[b] <= self.gap_max:
                out[p] = frames[b, p]  # no later frame holds it yet: hold
                filled += 1
            elif b < 0 and a >= 0 and times[a] - s <= self.gap_max:
                out[p] = frames[a, p]  # not seen before s yet (a stream's start)
                filled += 1
            else:
                gap = True
        return out, s, filled, gap

    def _window(self, frame: int) -> StreamWindow:
        pts, ts, filled, gaps = zip(*self.samples, strict=True)
        return StreamWindow(np.stack(pts), np.array(ts), int(sum(filled)), any(gaps), frame)
