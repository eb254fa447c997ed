"""`hogcn view --data DIR`: replay a dataset's takes with in-process predictions.

GUI: the take (the paper's released sample included when it is beside the project), one window or
continuous playback, the method (HO-GCN, its ablations, the baselines), play and pause, speed, a
timeline slider over the take's windows, and the current window's errors per future frame
(MPJPE-H, MPJPE-O, Trans., Rot.) beside the scene.
"""

import logging
import threading
import time
from pathlib import Path

import numpy as np

from capture.windows import OBSERVED, take_windows
from model.methods import Method
from model.metrics import prediction_errors
from model.predictor import CHECKPOINTS, Predictor
from viewer.scene import Drawing, Frames, follow, layer_toggles, make_server

log = logging.getLogger("hogcn.viewer")
REAL_SAMPLE = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"


def available_methods() -> list[str]:
    return [m.value for m in Method if not m.learned or (CHECKPOINTS / f"{m.value}.pt").is_file()]


def load_takes(data: Path | None, real: bool = True) -> dict[str, object]:
    """Name → take: the folder's takes, then the released real sample(s)."""
    from capture.take import load, take_files

    takes = {}
    if data is not None:
        for p in take_files(data):
            takes[p.stem] = load(p)
    if real:
        from capture.importers.paper import import_paper

        for f in sorted(REAL_SAMPLE.glob("*.data")):
            for i, t in enumerate(import_paper(f)):
                takes[f"real: {f.stem}" + (f" ({i})" if i else "")] = t
    takes = {k: t for k, t in takes.items() if t.meta.has_object}
    if not takes:
        raise ValueError(
            f"no takes with an object in {data} (and no real sample beside the project)"
        )
    return takes


class Replay:
    def __init__(
        self, takes: dict, port: int, host: str = "0.0.0.0", method: str = "hogcn"
    ) -> None:
        self.takes = takes
        self.server = make_server(port, host, label="HO-GCN replay")
        self.drawing = Drawing(self.server, "replay")
        self.predictors: dict[str, Predictor] = {}
        self.cache: dict[tuple[str, str], dict] = {}
        self.camera: dict = {}
        self.lock = threading.RLock()  # GUI callbacks run inside value assignments
        gui = self.server.gui
        gui.add_markdown("### HO-GCN: replay")
        names = tuple(takes)
        methods = available_methods()
        self.take = gui.add_dropdown("Take", options=names, initial_value=names[0])
        self.method = gui.add_dropdown("Method", options=tuple(methods),
                                       initial_value=method if method in methods else methods[0])  # fmt: skip
        self.mode = gui.add_dropdown(
            "Mode", options=("continuous", "single window"), initial_value="continuous"
        )
        self.play = gui.add_button("Pause")
        self.speed = gui.add_slider("Speed", min=0.25, max=4.0, step=0.25, initial_value=1.0)
        self.timeline = gui.add_slider("Window", min=0, max=1, step=1, initial_value=0)
        self.errors_md = gui.add_markdown("")
        self.toggles = layer_toggles(self.server, [self.drawing])
        self.playing = True

        @self.play.on_click
        def _(_event) -> None:
            self.playing = not self.playing
            self.play.label = "Pause" if self.playing else "Play"

        @self.take.on_update
        def _(_event) -> None:
            self._select()

        @self.method.on_update
        def _(_event) -> None:
            self._select()

        @self.timeline.on_update
        def _(_event) -> None:
            self._draw(int(self.timeline.value))

        self._select()
        self._stop = False
        self.thread = threading.Thread(target=self._run, name="hogcn-replay", daemon=True)
        self.thread.start()

    def predictions(self, take_name: str, method: str) -> dict:
        """All windows of a take and one method's predictions and errors, computed once."""
        key = (take_name, method)
        if key not in self.cache:
            w = take_windows(self.takes[take_name])
            p = self.predictors.get(method) or self.predictors.setdefault(
                method, Predictor.load(method)
            )
            obj = self.takes[take_name].meta.object
            pred = p.predict(
                w["human"][:, :OBSERVED], w["keypoints"][:, :OBSERVED], [obj] * len(w["human"])
            )
            err = prediction_errors(pred, w["human"], w["keypoints"], w["delta"])
            self.cache[key] = {"windows": w, "pred": pred, "errors": err, "object": obj}
        return self.cache[key]

    def _select(self) -> None:
        with self.lock:
            d = self.predictions(self.take.value, self.method.value)
            n = len(d["windows"]["human"])
            self.timeline.max = max(1, n - 1)
            self.timeline.value = min(int(self.timeline.value), n - 1)
        self._draw(int(self.timeline.value))

    def _draw(self, i: int) -> None:
        with self.lock:
            d = self.predictions(self.take.value, self.method.value)
            w, p, e = d["windows"], d["pred"], d["errors"]
            i = int(np.clip(i, 0, len(w["human"]) - 1))
            self.drawing.draw(Frames(
                object=d["object"], human_in=w["human"][i, :OBSERVED], keypoints_in=w["keypoints"][i, :OBSERVED],
                human_pred=p.human[i], keypoints_pred=p.object_keypoints[i],
                human_true=w["human"][i, OBSERVED:], keypoints_true=w["keypoints"][i, OBSERVED:],
            ))  # fmt: skip
            follow(self.server, w["human"][i, OBSERVED - 1], self.camera)
            self.errors_md.content = error_table(e, i, self.method.value, w["start_s"][i])

    def _run(self) -> None:
        while not self._stop:
            time.sleep(0.1 / float(self.speed.value))  # windows are 0.1 s apart
            if not self.playing or self.mode.value != "continuous":
                continue
            try:
                n = int(self.timeline.max) + 1
                self.timeline.value = (int(self.timeline.value) + 1) % n  # on_update draws
            except Exception:
                log.exception("replay step failed")

    def close(self) -> None:
        self._stop = True
        self.server.stop()


def error_table(e: dict, i: int, method: str, start_s: float) -> str:
    head = "| | " + " | ".join(f"{0.1 * (k + 1):.1f}" for k in range(10)) + " |"
    rows = [f"**{method}**, window at {start_s:.1f} s · error at each future second (s)", "",
            head, "|---" * 11 + "|"]  # fmt: skip
    for key, label in (("mpjpe_h_mm", "MPJPE-H mm"), ("mpjpe_o_mm", "MPJPE-O mm"),
                       ("trans_mm", "Trans. mm"), ("rot_mrad", "Rot. mrad")):  # fmt: skip
        rows.append(f"| {label} | " + " | ".join(f"{v:.0f}" for v in e[key][i]) + " |")
    return "\n".join(rows)
