"""The service's settings: one object, from flags (`hogcn serve --port …`) and `HOGCN_*`
environment variables (`HOGCN_PORT=9000`, `HOGCN_API_KEY=…`); flags win."""

import re
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="HOGCN_", extra="forbid")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    viewer: bool = True  # start the viser scene in the same process
    viewer_port: int = Field(8080, ge=0, le=65535)
    method: str = "hogcn"  # the served method (CONVENTIONS.md's names)
    checkpoint: Path | None = None  # default: the bundled one for `method`
    backend: str = "auto"  # auto (ONNX Runtime where installed), onnx or torch
    # Micro-batching: requests waiting when a forward pass ends go into the next one, up to
    # max_batch; an idle server dispatches at once unless max_wait_ms asks it to wait for more.
    max_batch: int = Field(64, ge=1, le=4096)
    max_wait_ms: float = Field(0.0, ge=0, le=1000)
    # Limits.
    max_body_bytes: int = Field(
        8_000_000, ge=1024
    )  # HTTP request body (413 beyond): 256 windows fit
    max_batch_windows: int = Field(256, ge=1)  # windows in one POST /predict/batch
    max_message_bytes: int = Field(262_144, ge=1024)  # one WebSocket message (1009 beyond)
    max_streams: int = Field(256, ge=1)  # open WebSocket streams (1013 beyond)
    stream_queue: int = Field(1, ge=1, le=64)  # windows waiting per stream; newest wins
    max_stream_errors: int = Field(50, ge=1)  # consecutive bad messages before closing (1008)
    gap_max_s: float = Field(0.25, gt=0)  # longest per-joint gap a stream interpolates
    api_key: str | None = None  # bearer token for HTTP and WebSocket; none: open
    cors_origins: list[str] = []  # closed unless configured
    threads: int = Field(0, ge=0)  # inference threads; 0: torch's default
    # Scale-out (`hogcn serve --engine ray`, server.ray_serve): replicas of the app on Ray Serve,
    # each with its own model. A fixed number of replicas, or autoscaling between "MIN:MAX" that
    # aims at `target_ongoing_requests` per replica (an open WebSocket stream counts as one).
    engine: Literal["uvicorn", "ray"] = "uvicorn"
    replicas: int = Field(2, ge=1, le=1024)
    autoscale: str | None = None  # "MIN:MAX"; overrides `replicas`
    target_ongoing_requests: float = Field(8.0, gt=0)
    replica_cpus: float = Field(1.0, gt=0)  # Ray CPUs per replica: 1 lets two replicas fit 2 cores

    @field_validator("autoscale")
    @classmethod
    def _min_max(cls, v: str | None) -> str | None:
        if v is None:
            return v
        m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", v)
        if not m:
            raise ValueError("expected MIN:MAX replicas, e.g. 1:4")
        low, high = int(m[1]), int(m[2])
        if low > high:
            raise ValueError(f"MIN ({low}) is over MAX ({high})")
        if high < 1:
            raise ValueError("MAX must be at least 1 replica")
        return f"{low}:{high}"

    @property
    def autoscale_range(self) -> tuple[int, int] | None:
        """(min, max) replicas when autoscaling, else None."""
        if self.autoscale is None:
            return None
        low, high = self.autoscale.split(":")
        return int(low), int(high)

    @property
    def max_replicas(self) -> int:
        return self.autoscale_range[1] if self.autoscale else self.replicas
