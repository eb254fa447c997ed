"""The service's settings: one object, from flags (`hogcn serve --port …`) and `HOGCN_*`
environment variables (`HOGCN_PORT=9000`, `HOGCN_API_KEY=…`); flags win."""

from pathlib import Path

from pydantic import Field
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
