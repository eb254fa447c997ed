"""POST /predict and /predict/batch: same answers as the in-process model, in the caller's axes
and units; every bad input a 4xx naming the field and the value."""

import json

import numpy as np
import pytest
from fastapi.testclient import TestClient

from capture.geometry import zup_to_yup
from model import Predictor
from server.app import create_app
from server.settings import Settings
from tests.server.conftest import as_array, wait_ready, window_body


def test_predict_matches_the_in_process_model(client, windows):
    body = window_body(windows, 5, "box7")
    r = client.post("/predict", json=body)
    assert r.status_code == 200, r.text
    doc = r.json()
    want = Predictor.load().predict(
        windows["human"][5:6, :10], windows["keypoints"][5:6, :10], ["box7"]
    )
    assert np.abs(as_array(doc["human"]) - want.human[0]).max() < 2e-6
    assert np.abs(as_array(doc["object_keypoints"]) - want.object_keypoints[0]).max() < 2e-6
    assert np.abs(as_array(doc["delta"]) - want.delta[0]).max() < 2e-6
    assert np.abs(as_array(doc["moving"]) - want.moving[0]).max() < 1e-4
    assert doc["model"]["name"] == "hogcn" and doc["model"]["backend"] == "onnx"
    assert doc["latency_ms"] > 0 and doc["batch_size"] >= 1
    # And it predicts: better than standing still on this take.
    err = np.linalg.norm(as_array(doc["human"]) - windows["human"][5, 10:], axis=-1).mean()
    still = np.linalg.norm(windows["human"][5, 9:10] - windows["human"][5, 10:], axis=-1).mean()
    assert err < still


def test_millimetres_and_y_up_come_back_in_kind(client, windows):
    base = client.post("/predict", json=window_body(windows, 8)).json()
    yup = {
        "object": "box",
        "up_axis": "y",
        "units": "mm",
        "human": (zup_to_yup(windows["human"][8, :10]) * 1000).tolist(),
        "object_keypoints": (zup_to_yup(windows["keypoints"][8, :10]) * 1000).tolist(),
    }
    r = client.post("/predict", json=yup)
    assert r.status_code == 200, r.text
    doc = r.json()
    assert np.abs(as_array(doc["human"]) - zup_to_yup(as_array(base["human"])) * 1000).max() < 0.01
    d, d0 = as_array(doc["delta"]), as_array(base["delta"])
    assert np.abs(d[:, :3] - zup_to_yup(d0[:, :3]) * 1000).max() < 0.01
    assert np.abs(d[:, 3:] - zup_to_yup(d0[:, 3:])).max() < 1e-5


def test_batch(client, windows):
    bodies = [window_body(windows, i) for i in range(0, 12, 3)]
    r = client.post("/predict/batch", json={"windows": bodies})
    assert r.status_code == 200, r.text
    got = r.json()["predictions"]
    assert len(got) == 4
    one = client.post("/predict", json=bodies[2]).json()
    assert np.abs(as_array(got[2]["human"]) - as_array(one["human"])).max() < 2e-6


def _bad(client, body, status=422, path="/predict", raw=None):
    r = (client.post(path, content=raw, headers={"content-type": "application/json"})
         if raw is not None else client.post(path, json=body))  # fmt: skip
    assert r.status_code == status, r.text
    return r.json()["detail"]


def test_bad_windows_name_the_field_and_the_value(client, windows):
    good = window_body(windows, 0)
    detail = _bad(client, good | {"object": "sofa"})
    assert "object" in detail and "sofa" in detail
    detail = _bad(client, good | {"human": good["human"][:9]})
    assert detail.startswith("human:") and "at least 10" in detail
    short = json.loads(json.dumps(good))
    short["object_keypoints"][2][3] = [1.0, 2.0]
    assert "object_keypoints[2][3]" in _bad(client, short)
    detail = _bad(client, None, raw=_json_with(good, (3, 4, 1), "NaN"))
    assert "human[3][4][1]" in detail and "NaN" in detail
    assert "human[1][0][0]" in _bad(client, None, raw=_json_with(good, (1, 0, 0), "Infinity"))
    wrong = json.loads(json.dumps(good))
    wrong["human"][0][0][2] = "high"
    detail = _bad(client, wrong)
    assert "human[0][0][2]" in detail and '"high"' in detail
    assert "units" in _bad(client, good | {"units": "inch"}) and "inch" in _bad(
        client, good | {"units": "inch"}
    )
    assert "colour" in _bad(client, good | {"colour": "red"})
    assert "human[0][0][0]" in _bad(client, _replace(good, 1e9))
    assert "timestamps" in _bad(client, good | {"timestamps": [0.1 * i for i in range(9, -1, -1)]})
    assert "JSON" in _bad(client, None, raw="{not json") or "json" in _bad(
        client, None, raw="{not json"
    )
    assert _bad(client, None, raw="[1, 2, 3]")


def _json_with(body, index, token: str) -> str:
    """The body as JSON text with one human coordinate replaced by a bare token (NaN, …)."""
    b = json.loads(json.dumps(body))
    f, j, c = index
    b["human"][f][j][c] = 123456.75
    return json.dumps(b).replace("123456.75", token)


def _replace(body, value):
    b = json.loads(json.dumps(body))
    b["human"][0][0][0] = value
    return b


def test_size_limits(client, windows):
    r = client.post(
        "/predict", content=b" " * 9_000_000, headers={"content-type": "application/json"}
    )
    assert r.status_code == 413 and "limit" in r.json()["detail"]

    def chunks():  # no content-length: counted as it streams
        for _ in range(90):
            yield b" " * 100_000

    r = client.post("/predict", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413
    many = {"windows": [window_body(windows, 0)] * 257}
    r = client.post("/predict/batch", json=many)
    assert r.status_code == 413 and "257" in r.json()["detail"]


def test_health_models_descriptors_metrics(client):
    assert client.get("/health/live").json() == {"status": "live"}
    ready = client.get("/health/ready").json()
    assert ready["status"] == "ready" and ready["model"]["name"] == "hogcn"
    (m,) = client.get("/models").json()["models"]
    assert m["descriptor_hash"] and m["version"].endswith(f"epoch{m['epoch']}")
    from descriptors import cache

    d = client.get("/descriptors/table").json()
    assert np.abs(as_array(d["values"]) - cache.load()["table"]).max() < 1e-6
    assert client.get("/descriptors/sofa").status_code == 404
    text = client.get("/metrics").text
    for name in ("hogcn_requests_total", "hogcn_errors_total", "hogcn_latency_seconds_bucket",
                 "hogcn_queue_seconds_bucket", "hogcn_batch_size_bucket", "hogcn_open_streams"):  # fmt: skip
        assert name in text, name
    assert 'hogcn_errors_total{kind="validation"}' in text


def test_openapi_publishes_every_message(client):
    doc = client.get("/openapi.json").json()
    for name in ("Window", "Prediction", "BatchRequest", "Hello", "WindowMessage", "FrameMessage",
                 "Ready", "StreamPrediction", "StreamError"):  # fmt: skip
        assert name in doc["components"]["schemas"], name
    assert {"/predict", "/predict/batch", "/health/ready", "/metrics"} <= set(doc["paths"])


def test_api_key_and_cors():
    with TestClient(create_app(Settings(viewer=False, api_key="s3cret"))) as c:
        assert c.get("/health/live").status_code == 200  # probes need no key
        assert c.get("/models").status_code == 401
        wait_ready(c)
        assert c.get("/models", headers={"Authorization": "Bearer s3cret"}).status_code == 200
        assert c.get("/metrics", headers={"Authorization": "Bearer nope"}).status_code == 401
        r = c.options(
            "/predict",
            headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"},
        )
        assert "access-control-allow-origin" not in r.headers
    with TestClient(create_app(Settings(viewer=False, cors_origins=["http://lab.example"]))) as c:
        r = c.options(
            "/predict",
            headers={"Origin": "http://lab.example", "Access-Control-Request-Method": "POST"},
        )
        assert r.headers.get("access-control-allow-origin") == "http://lab.example"


def test_not_ready_until_loaded_and_a_clear_failure(tmp_path):
    broken = tmp_path / "broken.pt"
    broken.write_bytes(b"not a checkpoint")
    with TestClient(create_app(Settings(viewer=False, checkpoint=broken))) as c:
        for _ in range(100):
            r = c.get("/health/ready")
            if "failed" in r.json()["detail"]:
                break
        assert r.status_code == 503 and "cannot be loaded safely" in r.json()["detail"]
        r = c.post("/predict", json={"object": "box", "human": [], "object_keypoints": []})
        assert r.status_code in (422, 503)
        assert c.get("/health/live").status_code == 200


@pytest.mark.parametrize("method", ["constant-velocity", "cte"])
def test_serves_other_methods(method, windows):
    with TestClient(create_app(Settings(viewer=False, method=method))) as c:
        wait_ready(c)
        doc = c.post("/predict", json=window_body(windows, 3)).json()
        assert doc["model"]["name"] == method
        want = Predictor.load(method).predict(
            windows["human"][3:4, :10], windows["keypoints"][3:4, :10], ["box"]
        )
        assert np.abs(as_array(doc["human"]) - want.human[0]).max() < 2e-6
