"""The messages of the API, shared by HTTP and WebSocket and published in the OpenAPI document.

A window is what `Predictor.predict` takes for one sample, in the caller's axes and units:
10 frames at 10 Hz of 21 joints (CONVENTIONS.md's order) and of the object's 12 keypoints.
A prediction is the next 10 frames, in the same axes and units.
"""

import json
from typing import Annotated, Literal

import orjson
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, TypeAdapter

from capture.objects import resolve_category

FRAMES, JOINTS, KEYPOINTS = 10, 21, 12


def dumps(doc: dict) -> bytes:
    """JSON of a reply, numpy arrays included (orjson: about 10× the standard library's speed)."""
    return orjson.dumps(doc, option=orjson.OPT_SERIALIZE_NUMPY)


def _known_object(name: str) -> str:
    resolve_category(name)  # raises naming the value and what is known
    return name


def _increasing(ts: list[float] | None) -> list[float] | None:
    if ts is not None:
        for i in range(1, len(ts)):
            if ts[i] <= ts[i - 1]:
                raise ValueError(
                    f"timestamps must increase: entry {i} ({ts[i]}) follows {ts[i - 1]}"
                )
    return ts


Finite = Annotated[float, Field(allow_inf_nan=False)]
# A coordinate beyond a million (1 km in millimetres) is a unit or encoding error, not a lab.
Coordinate = Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]
Point = Annotated[list[Coordinate], Field(min_length=3, max_length=3, description="x, y, z")]
MaybePoint = Point | None  # null where the capture lost the joint or keypoint
ObjectName = Annotated[
    str,
    AfterValidator(_known_object),
    Field(description="instance id (chair3, box7, table1, …) or category (chair, box, …)"),
]
UpAxis = Annotated[Literal["z", "y"], Field(description='"z" (default) or "y" (Motive streams)')]
Units = Annotated[Literal["m", "mm"], Field(description='"m" (default) or "mm"')]


class Window(BaseModel):
    """Ten observed frames at 10 Hz."""

    model_config = ConfigDict(extra="forbid")

    object: ObjectName
    human: Annotated[
        list[Annotated[list[Point], Field(min_length=JOINTS, max_length=JOINTS)]],
        Field(min_length=FRAMES, max_length=FRAMES, description="10 × 21 × 3 joint positions"),
    ]
    object_keypoints: Annotated[
        list[Annotated[list[Point], Field(min_length=KEYPOINTS, max_length=KEYPOINTS)]],
        Field(min_length=FRAMES, max_length=FRAMES, description="10 × 12 × 3 keypoint positions"),
    ]
    up_axis: UpAxis = "z"
    units: Units = "m"
    timestamps: Annotated[
        list[Finite] | None,
        Field(min_length=FRAMES, max_length=FRAMES, description="seconds, increasing"),
        AfterValidator(_increasing),
    ] = None


class BatchRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    windows: list[Window] = Field(min_length=1)


class ModelInfo(BaseModel):
    name: str
    version: str = Field(description="checkpoint hash and epoch, or the baseline's name")
    backend: str = Field(description="onnx, torch or numpy")


class Prediction(BaseModel):
    """The next 10 frames (0.1 … 1.0 s after the last observed one), in the window's axes and
    units; rotations in radians."""

    human: list[list[list[float]]] = Field(description="10 × 21 × 3 joint positions")
    object_keypoints: list[list[list[float]]] = Field(description="10 × 12 × 3 keypoints")
    delta: list[list[float]] = Field(
        description="10 × 6: translation (units) and axis-angle (rad) from frame K"
    )
    moving: list[float] = Field(description="10 probabilities that the object moves")
    model: ModelInfo
    latency_ms: float = Field(description="server time from arrival to answer")
    queue_ms: float = Field(description="of which waiting for a forward pass")
    batch_size: int = Field(description="windows in the forward pass that answered this one")


class BatchPrediction(BaseModel):
    predictions: list[Prediction]


class ErrorBody(BaseModel):
    detail: str
    errors: list[dict] = []


# WebSocket messages (`WS /stream`): client → server.
class Hello(BaseModel):
    model_config = ConfigDict(extra="forbid")

    type: Literal["hello"]
    object: ObjectName
    up_axis: UpAxis = "z"
    units: Units = "m"
    rate_hz: Annotated[float, Field(gt=0, le=1000)] = Field(
        120.0, description="capture rate of frame messages (their time when they carry no t)"
    )


class WindowMessage(Window):
    """A whole window; object, axes and units default to the hello's."""

    type: Literal["window"]
    seq: int
    object: ObjectName | None = None  # type: ignore[assignment]
    up_axis: UpAxis | None = None  # type: ignore[assignment]
    units: Units | None = None  # type: ignore[assignment]


class FrameMessage(BaseModel):
    """One capture frame; null marks a lost joint or keypoint."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["frame"]
    frame: int = Field(description="frame id, increasing")
    t: Finite | None = Field(None, description="seconds; default frame / rate_hz")
    human: Annotated[list[MaybePoint], Field(min_length=JOINTS, max_length=JOINTS)]
    object_keypoints: Annotated[list[MaybePoint], Field(min_length=KEYPOINTS, max_length=KEYPOINTS)]


ClientMessage = Annotated[Hello | WindowMessage | FrameMessage, Field(discriminator="type")]
CLIENT_MESSAGE = TypeAdapter(ClientMessage)


# Server → client.
class Ready(BaseModel):
    type: Literal["ready"] = "ready"
    stream: int
    model: ModelInfo
    object: str
    up_axis: str
    units: str
    window_frames: int = FRAMES
    window_rate_hz: float = 10.0


class StreamPrediction(Prediction):
    type: Literal["prediction"] = "prediction"
    seq: int | None = Field(None, description="the window's seq")
    frame: int | None = Field(None, description="the frame that completed the window")
    dropped: int = Field(description="windows of this stream dropped so far (newest wins)")
    interpolated: int = Field(
        0, description="joint and keypoint samples of this window filled across a short gap"
    )


class StreamError(BaseModel):
    type: Literal["error"] = "error"
    code: str = Field(description="json, schema, binary, order, gap, busy or internal")
    detail: str
    seq: int | None = None
    frame: int | None = None


WEBSOCKET_SCHEMAS = (Hello, WindowMessage, FrameMessage, Ready, StreamPrediction, StreamError)


def describe_errors(errors: list[dict]) -> tuple[str, list[dict]]:
    """Pydantic errors → one readable line naming each field and value, and a compact list."""
    parts, compact = [], []
    for e in errors[:10]:
        loc = list(e.get("loc") or ())
        if loc and loc[0] == "body":
            loc = loc[1:]
        field = _field_path(loc) or "body"
        value = _short(e.get("input"))
        parts.append(f"{field}: {e.get('msg')} (got {value})")
        compact.append({"field": field, "message": e.get("msg"), "value": value})
    more = f" (and {len(errors) - 10} more)" if len(errors) > 10 else ""
    return "; ".join(parts) + more, compact


def _field_path(loc: list) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("hello", "window", "frame") and not out:
            continue  # the discriminated union's tag
        else:
            out += ("." if out else "") + str(part)
    return out


def _short(value, limit: int = 120) -> str:
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
