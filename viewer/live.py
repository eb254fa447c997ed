"""The live viewer inside `hogcn serve`: every WebSocket stream is a source.

For the chosen source it draws the observed second (ground-truth colours), the newest prediction
(purple and red) and, since the observed second now holds what happened after the prediction made
one second ago, that older prediction over its ground truth, with the running error. The service
publishes each prediction (server.app.Service.publish); this module keeps the newest per stream and
draws from its own thread, so drawing never delays an answer.
"""

import logging
import threading
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from server.convert import to_model
from viewer.scene import Drawing, Frames, follow, layer_toggles, make_server

log = logging.getLogger("hogcn.viewer")
HISTORY = 11  # windows kept per stream: the newest and the one a second (10 windows) before


@dataclass
class Source:
    stream: int
    object: str
    history: deque = field(default_factory=lambda: deque(maxlen=HISTORY))
    errors_h: list = field(default_factory=list)
    errors_o: list = field(default_factory=list)
    latency_ms: float = 0.0
    fresh: bool = False


def _one_second_apart(old: dict, new: dict) -> bool:
    if new.get("seq") is not None and old.get("seq") is not None:
        return new["seq"] - old["seq"] == 10
    if new.get("frame") is not None and old.get("frame") is not None:
        return abs((new["frame"] - old["frame"]) / new["rate_hz"] - 1.0) < 0.02
    return False


class LiveViewer:
    def __init__(self, port: int, host: str = "0.0.0.0") -> None:
        self.server = make_server(port, host, label="HO-GCN live")
        self.sources: dict[int, Source] = {}
        self.lock = threading.Lock()
        self.wake = threading.Event()
        self.drawing = Drawing(self.server, "live")
        self.camera: dict = {}
        gui = self.server.gui
        gui.add_markdown("### HO-GCN: live streams")
        self.choice = gui.add_dropdown("Source", options=("(no stream yet)",))
        self.status = gui.add_markdown("Waiting for a WebSocket stream on /stream …")
        self.toggles = layer_toggles(self.server, [self.drawing])
        self._stop = False
        self.thread = threading.Thread(target=self._run, name="hogcn-viewer", daemon=True)
        self.thread.start()

    # Called on the service's event loop: store and signal, nothing more.
    def on_event(self, event: dict) -> None:
        if event["type"] == "closed":
            with self.lock:
                self.sources.pop(event["stream"], None)
            self.wake.set()
            return
        if event["type"] != "prediction":
            return
        body, up, units = event["prediction"], event["up_axis"], event["units"]
        entry = {
            "human_in": np.asarray(event["human"]),
            "keypoints_in": np.asarray(event["keypoints"]),
            "human_pred": to_model(np.asarray(body["human"]), up, units),
            "keypoints_pred": to_model(np.asarray(body["object_keypoints"]), up, units),
            "seq": body.get("seq"),
            "frame": body.get("frame"),
            "rate_hz": event.get("rate_hz", 120.0),
        }
        with self.lock:
            src = self.sources.setdefault(event["stream"], Source(event["stream"], event["object"]))
            src.history.append(entry)
            src.latency_ms = float(body["latency_ms"])
            if len(src.history) == HISTORY and _one_second_apart(src.history[0], entry):
                old = src.history[0]
                src.errors_h.append(
                    float(np.linalg.norm(old["human_pred"] - entry["human_in"], axis=-1).mean())
                )
                src.errors_o.append(
                    float(
                        np.linalg.norm(
                            old["keypoints_pred"] - entry["keypoints_in"], axis=-1
                        ).mean()
                    )
                )
            src.fresh = True
        self.wake.set()

    def _run(self) -> None:
        while not self._stop:
            self.wake.wait(1.0)
            self.wake.clear()
            try:
                self._refresh()
            except Exception:  # a drawing fault must never stop the viewer
                log.exception("viewer refresh failed")

    def _refresh(self) -> None:
        with self.lock:
            names = {f"stream {s.stream} ({s.object})": s.stream for s in self.sources.values()}
            if not names:
                if self.choice.options != ("(no stream yet)",):
                    self.choice.options = ("(no stream yet)",)
                return
            if tuple(names) != tuple(self.choice.options):
                keep = self.choice.value if self.choice.value in names else next(iter(names))
                self.choice.options = tuple(names)
                self.choice.value = keep
            src = self.sources.get(names.get(self.choice.value))
            if src is None or not src.fresh:
                return
            src.fresh = False
            new = src.history[-1]
            old = (
                src.history[0]
                if len(src.history) == HISTORY and _one_second_apart(src.history[0], new)
                else None
            )
            err_h = np.mean(src.errors_h[-100:]) * 1e3 if src.errors_h else None
            err_o = np.mean(src.errors_o[-100:]) * 1e3 if src.errors_o else None
            latency = src.latency_ms
        # Newest observed second; the prediction made a second ago over it (what happened), and the
        # newest prediction beyond it.
        self.drawing.draw(Frames(
            object=src.object, human_in=new["human_in"], keypoints_in=new["keypoints_in"],
            human_pred=old["human_pred"] if old else new["human_pred"],
            keypoints_pred=old["keypoints_pred"] if old else new["keypoints_pred"],
            human_true=new["human_in"] if old else None,
            keypoints_true=new["keypoints_in"] if old else None,
        ))  # fmt: skip
        self._draw_next(src.object, new)
        follow(self.server, new["human_in"][-1], self.camera)
        self.status.content = (
            f"**{self.choice.value}** · latency {latency:.1f} ms · running error over the last "
            f"{min(len(src.errors_h), 100)} predictions checked one second later: "
            + (f"MPJPE-H {err_h:.0f} mm, MPJPE-O {err_o:.0f} mm" if err_h is not None else "(a second of stream needed)")
        )  # fmt: skip

    def _draw_next(self, obj: str, new: dict) -> None:
        """The newest prediction, thin, beyond the observed second."""
        from capture.objects import conceptual_model, resolve_category
        from capture.skeleton import BONES
        from viewer.scene import PREDICTED_HUMAN, PREDICTED_OBJECT, _segments, screen_px

        links = conceptual_model(resolve_category(obj)).links
        scene = self.server.scene
        h = self.drawing
        node = scene.add_line_segments("/live/next/human", _segments(new["human_pred"][-1], BONES),
                                       colors=PREDICTED_HUMAN, **screen_px(2.0))  # fmt: skip
        h.keep("predicted_human", node)
        node = scene.add_line_segments("/live/next/object", _segments(new["keypoints_pred"][-1], links),
                                       colors=PREDICTED_OBJECT, **screen_px(2.0))  # fmt: skip
        h.keep("predicted_object", node)

    def close(self) -> None:
        self._stop = True
        self.wake.set()
        self.server.stop()


def attach(app, settings) -> LiveViewer:
    """Start the live viewer on `settings.viewer_port` and subscribe it to the app's service."""
    viewer = LiveViewer(settings.viewer_port, settings.host)
    app.state.service.listeners.append(viewer.on_event)
    log.info("viewer on http://%s:%d", settings.host, settings.viewer_port)
    return viewer
