"""The service on the bundled HO-GCN, in process (TestClient) and on a real loopback port."""

import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings


def wait_ready(client: TestClient, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if client.get("/health/ready").status_code == 200:
            return
        time.sleep(0.05)
    raise AssertionError(f"not ready after {timeout} s: {client.get('/health/ready').json()}")


@pytest.fixture(scope="session")
def client():
    with TestClient(create_app(Settings(viewer=False))) as c:
        wait_ready(c)
        yield c


@pytest.fixture(scope="session")
def demo_take(tmp_path_factory):
    """One synthetic take (a box pushed forward), 120 Hz."""
    from capture.synth.synthesize import dataset_specs, synthesize_take

    spec = next(s for s in dataset_specs(60, seed=3) if s.object_id.startswith("box"))
    return synthesize_take(spec, seed=3)


@pytest.fixture(scope="session")
def windows(demo_take):
    from capture.windows import take_windows

    w = take_windows(demo_take)
    assert len(w["human"]) >= 20
    return w


def window_body(windows, i: int, obj: str = "box") -> dict:
    return {
        "object": obj,
        "human": windows["human"][i, :10].tolist(),
        "object_keypoints": windows["keypoints"][i, :10].tolist(),
    }


def as_array(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)
