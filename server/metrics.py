"""Prometheus metrics of one app (its own registry, so several apps in one process never mix)."""

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest

LATENCY_BUCKETS = (0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
BATCH_BUCKETS = (1, 2, 4, 8, 16, 32, 64, 128, 256, 512)


class Metrics:
    def __init__(self) -> None:
        r = self.registry = CollectorRegistry()
        self.requests = Counter(
            "hogcn_requests", "Requests by endpoint (HTTP) or message type (stream)",
            ["endpoint"], registry=r,
        )  # fmt: skip
        self.errors = Counter("hogcn_errors", "Errors by kind", ["kind"], registry=r)
        self.predictions = Counter("hogcn_predictions", "Windows predicted", registry=r)
        self.dropped = Counter(
            "hogcn_dropped_windows", "Stream windows dropped (newest wins)", registry=r
        )
        self.latency = Histogram(
            "hogcn_latency_seconds", "Arrival to answer, per window", buckets=LATENCY_BUCKETS,
            registry=r,
        )  # fmt: skip
        self.queue_time = Histogram(
            "hogcn_queue_seconds", "Waiting for a forward pass, per window",
            buckets=LATENCY_BUCKETS, registry=r,
        )  # fmt: skip
        self.batch_size = Histogram(
            "hogcn_batch_size", "Windows per forward pass", buckets=BATCH_BUCKETS, registry=r
        )
        self.streams = Gauge("hogcn_open_streams", "Open WebSocket streams", registry=r)

    def render(self) -> bytes:
        return generate_latest(self.registry)
