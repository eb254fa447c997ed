"""Drawing a window and its prediction in a viser scene: the observed second, the predicted
second over what happened.

Layers (each a GUI checkbox): the observed second (human skeleton at frame K with its joints'
paths, the object's conceptual-model links and keypoints), the predicted human (purple) and object
(red), and the ground truth human (blue) and object (green). A future second is drawn as the pose
at its end (1.0 s) and the paths of the joints and keypoints through its ten frames. Updates are
grouped (`server.atomic()`) so a browser never shows half a frame.
"""

from dataclasses import dataclass

import numpy as np
import viser

from capture.objects import conceptual_model, resolve_category
from capture.skeleton import BONES, HIP

# Colours (RGB 0–255): the legend in the GUI names them.
PREDICTED_HUMAN = (150, 40, 210)  # purple
PREDICTED_OBJECT = (225, 30, 30)  # red
TRUE_HUMAN = (30, 90, 235)  # blue
TRUE_OBJECT = (20, 170, 60)  # green
FLOOR = (200, 200, 200)


def screen_px(width: float) -> dict:
    """Line thickness in screen pixels, whatever the distance (viser's `thickness_units`)."""
    return {"thickness": width, "thickness_units": "screen"}


LAYERS = {
    "observed": "observed second (truth colours)",
    "predicted_human": "predicted human (purple)",
    "predicted_object": "predicted object (red)",
    "true_human": "ground-truth human (blue)",
    "true_object": "ground-truth object (green)",
}
LEGEND = (
    "**Colours** · <span style='color:rgb(150,40,210)'>■</span> predicted human · "
    "<span style='color:rgb(225,30,30)'>■</span> predicted object · "
    "<span style='color:rgb(30,90,235)'>■</span> ground-truth human · "
    "<span style='color:rgb(20,170,60)'>■</span> ground-truth object · "
    "the observed second in the ground-truth colours, lighter"
)


@dataclass
class Frames:
    """What one drawing shows, metres, Z up: observed (10, 21, 3) and (10, 12, 3); future
    predicted and true, each (10, 21, 3) and (10, 12, 3), or None where unknown."""

    object: str
    human_in: np.ndarray
    keypoints_in: np.ndarray
    human_pred: np.ndarray | None = None
    keypoints_pred: np.ndarray | None = None
    human_true: np.ndarray | None = None
    keypoints_true: np.ndarray | None = None


def _lighter(rgb, amount=0.45):
    return tuple(int(c + (255 - c) * amount) for c in rgb)


def _segments(points: np.ndarray, pairs) -> np.ndarray:
    """(P, 3) and index pairs → (S, 2, 3) line segments."""
    pairs = np.asarray(pairs)
    return np.stack([points[pairs[:, 0]], points[pairs[:, 1]]], axis=1).astype(np.float32)


def _paths(track: np.ndarray) -> np.ndarray:
    """(T, P, 3) → (P·(T−1), 2, 3): each point's path, frame to frame."""
    a, b = track[:-1], track[1:]
    return np.stack([a, b], axis=2).transpose(1, 0, 2, 3).reshape(-1, 2, 3).astype(np.float32)


class Drawing:
    """The scene nodes of one source, under `/<prefix>`, redrawn in place."""

    def __init__(self, server: viser.ViserServer, prefix: str = "scene") -> None:
        self.server, self.prefix = server, prefix
        self.visible = dict.fromkeys(LAYERS, True)
        self._nodes: dict[str, dict] = {k: {} for k in LAYERS}

    def set_visible(self, layer: str, on: bool) -> None:
        self.visible[layer] = on
        for node in self._nodes[layer].values():
            node.visible = on

    def draw(self, f: Frames) -> None:
        links = conceptual_model(resolve_category(f.object)).links
        with self.server.atomic():
            self._human("observed", "human_obs", f.human_in, _lighter(TRUE_HUMAN))
            self._object("observed", "object_obs", f.keypoints_in, links, _lighter(TRUE_OBJECT))
            if f.human_true is not None:
                self._human("true_human", "human_true", f.human_true, TRUE_HUMAN)
            if f.keypoints_true is not None:
                self._object("true_object", "object_true", f.keypoints_true, links, TRUE_OBJECT)
            # The prediction over the ground truth.
            if f.human_pred is not None:
                self._human("predicted_human", "human_pred", f.human_pred, PREDICTED_HUMAN)
            if f.keypoints_pred is not None:
                self._object(
                    "predicted_object", "object_pred", f.keypoints_pred, links, PREDICTED_OBJECT
                )
            for layer, missing in (("predicted_human", f.human_pred), ("predicted_object", f.keypoints_pred),
                                   ("true_human", f.human_true), ("true_object", f.keypoints_true)):  # fmt: skip
                if missing is None:
                    for node in self._nodes[layer].values():
                        node.visible = False

    def keep(self, layer: str, node) -> None:
        """Register a scene node under a layer (redrawn nodes replace their namesakes)."""
        node.visible = self.visible[layer]
        self._nodes[layer][node.name] = node

    def _human(self, layer, name, track, rgb) -> None:
        self._figure(layer, name, track, BONES, rgb, 0.035, "circle")

    def _object(self, layer, name, track, links, rgb) -> None:
        self._figure(layer, name, track, links, rgb, 0.04, "square")

    def _figure(self, layer, name, track, pairs, rgb, point_size, shape) -> None:
        """The last pose of `track` (T, P, 3) as segments between `pairs` and points, and every
        point's path through the T frames."""
        base, pose = f"/{self.prefix}/{name}", track[-1]
        scene = self.server.scene
        self.keep(
            layer,
            scene.add_line_segments(
                f"{base}/links", _segments(pose, pairs), colors=rgb, **screen_px(4.0)
            ),
        )
        self.keep(layer, scene.add_point_cloud(f"{base}/points", pose.astype(np.float32), colors=rgb,
                                               point_size=point_size, point_shape=shape))  # fmt: skip
        self.keep(
            layer,
            scene.add_line_segments(f"{base}/paths", _paths(track), colors=rgb, **screen_px(2.0)),
        )


def make_server(port: int, host: str = "0.0.0.0", label: str = "HO-GCN") -> viser.ViserServer:
    server = viser.ViserServer(host=host, port=port, label=label, verbose=False)
    server.scene.set_up_direction("+z")
    server.initial_camera.position = (3.0, -3.0, 2.2)
    server.initial_camera.look_at = (0.0, 0.0, 0.8)
    server.scene.add_grid("/floor", width=12.0, height=12.0, cell_size=0.5, plane="xy",
                          cell_color=FLOOR, section_color=(150, 150, 150))  # fmt: skip
    return server


def layer_toggles(server: viser.ViserServer, drawings) -> dict:
    """One checkbox per layer, applied to every drawing in `drawings` (a callable or list)."""
    boxes = {}
    with server.gui.add_folder("Layers"):
        server.gui.add_markdown(LEGEND)
        for layer, label in LAYERS.items():
            box = server.gui.add_checkbox(label, initial_value=True)

            @box.on_update
            def _(event, layer=layer, box=box) -> None:
                for d in drawings() if callable(drawings) else drawings:
                    d.set_visible(layer, box.value)

            boxes[layer] = box
    return boxes


def follow(server: viser.ViserServer, human: np.ndarray, state: dict) -> None:
    """Keep every client's camera on the actor: the look-at point eases to the hip, the camera
    keeps its offset."""
    hip = np.asarray(human[HIP], dtype=np.float64)
    target = np.array([hip[0], hip[1], 0.9])
    last = state.get("target")
    state["target"] = target if last is None else 0.7 * last + 0.3 * target
    for client in server.get_clients().values():
        cam = client.camera
        offset = np.asarray(cam.position) - np.asarray(cam.look_at)
        if last is None or np.linalg.norm(offset) < 1e-6 or np.linalg.norm(offset) > 20:
            offset = np.array([3.2, -3.2, 2.0])
        with client.atomic():
            cam.look_at = tuple(state["target"])
            cam.position = tuple(state["target"] + offset)
