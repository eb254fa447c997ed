"""The viewer in a real browser (Debian's Chromium, headless, WebGL in software): the page loads
and connects, the scene holds purple, red, blue and green pixels, and a layer switched off takes
its colour with it. Never skipped: without Chromium these tests fail with the command that
installs it (`make test` installs it where it can)."""

import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from server.launch import free_port, serve
from tests.viewer.cdp import chromium, screenshot

TOOLS = Path(__file__).resolve().parents[3] / "shared" / "tools"
BOX = "0,0,930,800"  # the scene, left of the GUI panel (1280 × 800 shots)


def _chromium() -> None:
    if chromium() is None:
        pytest.fail("Chromium is needed for the browser tests: apt-get install -y chromium "
                    "(`make test` does this when run as root on Debian)")  # fmt: skip


def shot(url: str, path, wait_s: float = 5.0) -> dict[str, int]:
    _chromium()
    screenshot(url, path, wait_s)
    counts = subprocess.run([str(TOOLS / "count-colors"), str(path), "--hues", "--box", BOX],
                            capture_output=True, text=True, timeout=60, check=True).stdout  # fmt: skip
    return {m[1]: int(m[2]) for m in re.finditer(r"^(\w+) (\d+)$", counts, re.M)}


@pytest.fixture(scope="module")
def replay():
    from hogcn.cmd_serve import DEMO
    from viewer.replay import Replay, load_takes

    takes = load_takes(DEMO, real=True)
    r = Replay(takes, free_port(), "127.0.0.1")
    r.playing = False
    r.take.value = next(k for k in takes if "box7" in k)
    # A window where the box moves most over the next second: prediction and truth apart.
    d = r.predictions(r.take.value, "hogcn")
    r.timeline.value = int(np.argmax(np.abs(d["windows"]["delta"][:, -1, :3]).sum(-1)))
    yield r
    r.close()


def test_replay_page_shows_all_four_colours_and_a_layer_switches_off(replay, tmp_path):
    r = replay
    url = f"http://127.0.0.1:{r.server.get_port()}"
    counts = shot(url, tmp_path / "replay.png")
    for hue in ("purple", "red", "blue", "green"):
        assert counts.get(hue, 0) > 150, counts
    r.toggles["predicted_human"].value = False  # what a click on its checkbox does
    try:
        off = shot(url, tmp_path / "off.png")
    finally:
        r.toggles["predicted_human"].value = True
    assert off.get("purple", 0) < 0.1 * counts["purple"], (counts, off)
    assert off.get("red", 0) > 0.5 * counts["red"] and off.get("blue", 0) > 0.5 * counts["blue"], (
        off
    )


def test_live_page_connects_and_draws_a_stream(tmp_path):
    viewer_port = free_port()
    with serve(
        "--demo", "--viewer-port", str(viewer_port), env={"HOGCN_VIEWER": "true"}, viewer=True
    ) as s:
        import json
        import urllib.request

        end = time.monotonic() + 60
        while time.monotonic() < end:  # a second and a half of stream: a prediction checked
            with urllib.request.urlopen(f"{s.http}/metrics") as m:
                text = m.read().decode()
            done = re.search(r"^hogcn_predictions_total (\d+)", text, re.M)
            if done and int(done[1]) > 15:
                break
            time.sleep(0.5)
        # A drawn live page shows each colour on about 250-2,000 pixels of the box. On a loaded
        # machine a screenshot can catch the page before the scene has arrived (about 100 of
        # each, none purple): up to three screenshots, each 8 s after its own page load.
        for attempt in range(3):
            counts = shot(f"http://127.0.0.1:{viewer_port}", tmp_path / f"live{attempt}.png", 8.0)
            if all(counts.get(hue, 0) > 50 for hue in ("purple", "red", "blue", "green")):
                break
        for hue in ("purple", "red", "blue", "green"):
            assert counts.get(hue, 0) > 50, counts
        with urllib.request.urlopen(f"{s.http}/health/ready") as r:
            assert json.loads(r.read())["streams"] >= 1
