"""OptiTrack NatNet, the UDP protocol Motive streams live data with: messages read and written.

Written from NaturalPoint's description of the NatNet bitstream (NatNetTypes.h and the SDK's
direct-depacketization notes) for the versions Motive 2.x–3.x speak: 3.0, 3.1, 4.0 and 4.1.
Everything is little-endian; strings are NUL-terminated.

Transport. Motive takes commands on UDP port 1510 and streams frames from port 1511, by
multicast (group 239.255.42.99 by default) or unicast. A message is `uint16 id, uint16 size`
followed by `size` bytes of payload. A client
  1. sends NAT_CONNECT (0) to the command port; Motive answers NAT_SERVERINFO (1):
     char[256] application name, uint8[4] application version, uint8[4] NatNet version and
     (3.0 on) uint64 clock frequency, uint16 data port, uint8 multicast flag, uint8[4] group;
  2. sends NAT_REQUEST_MODELDEF (4); Motive answers NAT_MODELDEF (5), the data descriptions:
     `int32 count`, then per dataset `int32 type` ((4.1) `int32 byte size`) and its body —
       marker set (0):  name, int32 n, n × name
       rigid body (1):  name, int32 id, int32 parent id, float[3] offset, int32 n,
                        n × float[3] marker offsets, n × int32 labels, (4.0 on) n × name
       skeleton (2):    name, int32 id, int32 n, n × rigid body (the bones; id = bone id,
                        parent id = the parent bone's id)
  3. receives NAT_FRAMEOFDATA (7): `int32 frame number`, then sections, each `int32 count`
     ((4.1) followed by `int32 byte size`) and its entries —
       marker sets:     name, int32 n, n × float[3]
       other markers:   float[3]                                   (legacy, unlabelled)
       rigid bodies:    int32 id, float[3] position, float[4] quaternion (x, y, z, w),
                        float mean marker error, uint16 params (bit 0: tracking valid)
       skeletons:       int32 id, int32 n, n × rigid body (id = skeleton id << 16 | bone id)
       assets (4.1):    int32 id, int32 n, n × rigid body, int32 m, m × labeled marker
       labeled markers: int32 id, float[3] position, float size, uint16 params, float residual
       force plates, devices: int32 id, int32 channels, per channel int32 n, n × float
     and a trailer: uint32 timecode, uint32 subframe, double timestamp (s), uint64 × 3 camera
     mid-exposure, data received and transmit clock ticks, ((4.1) uint32 × 2 precision time),
     uint16 params, int32 end of data (0).
In unicast Motive sends frames to the clients that keep themselves registered by sending
NAT_KEEPALIVE (10) from their data socket to its command port.

Positions are metres in Motive's streaming axes (Y up by default). Skeleton bones come in
global coordinates, or local ones (each bone's pose relative to its parent bone's), as
Motive's "Skeleton Coordinates" streaming setting says; `bone_positions` resolves both.

This module also serves frames: `encode_*` build the messages Motive sends, which the
stand-in server (capture/natnet_sim.py) uses.
"""

import asyncio
import re
import socket
import struct
import time
from collections.abc import AsyncIterator, Iterable
from dataclasses import dataclass, field

import numpy as np

from capture import geometry as g
from capture.objects import NUM_KEYPOINTS, instance_model
from capture.skeleton import JOINT, JOINT_NAMES

COMMAND_PORT, DATA_PORT = 1510, 1511
MULTICAST_GROUP = "239.255.42.99"

NAT_CONNECT, NAT_SERVERINFO, NAT_REQUEST, NAT_RESPONSE = 0, 1, 2, 3
NAT_REQUEST_MODELDEF, NAT_MODELDEF, NAT_REQUEST_FRAMEOFDATA, NAT_FRAMEOFDATA = 4, 5, 6, 7
NAT_MESSAGESTRING, NAT_DISCONNECT, NAT_KEEPALIVE, NAT_UNRECOGNIZED_REQUEST = 8, 9, 10, 100

TYPE_MARKER_SET, TYPE_RIGID_BODY, TYPE_SKELETON = 0, 1, 2
SUPPORTED_VERSIONS = ((3, 0), (3, 1), (4, 0), (4, 1))

_HEADER = struct.Struct("<HH")
_RIGID_BODY = struct.Struct("<i3f4ffH")  # 38 bytes
_LABELED_MARKER = struct.Struct("<i3ffHf")  # 26 bytes
_SERVER_INFO = struct.Struct("<256s4B4BQHB4B")


class NatNetError(ValueError):
    """A message that does not parse, or a version this module does not speak."""


def check_version(version: tuple[int, int]) -> tuple[int, int]:
    version = (int(version[0]), int(version[1]))
    if version not in SUPPORTED_VERSIONS:
        known = ", ".join(f"{a}.{b}" for a, b in SUPPORTED_VERSIONS)
        raise NatNetError(
            f"NatNet version {version[0]}.{version[1]} is not supported; known: {known}"
        )
    return version


def _sized(version: tuple[int, int]) -> bool:
    return version >= (4, 1)  # sections and datasets carry their byte size


# --- data ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ServerInfo:
    app_name: str
    app_version: tuple[int, int, int, int]
    natnet_version: tuple[int, int, int, int]
    clock_frequency: int = 0
    data_port: int = DATA_PORT
    multicast: bool = False
    multicast_group: str = MULTICAST_GROUP

    @property
    def version(self) -> tuple[int, int]:
        return self.natnet_version[:2]


@dataclass(frozen=True)
class RigidBodyDescription:
    name: str
    id: int
    parent_id: int = -1
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    marker_offsets: tuple[tuple[float, float, float], ...] = ()
    marker_labels: tuple[int, ...] = ()
    marker_names: tuple[str, ...] = ()


@dataclass(frozen=True)
class SkeletonDescription:
    name: str
    id: int
    bones: tuple[RigidBodyDescription, ...]


@dataclass(frozen=True)
class MarkerSetDescription:
    name: str
    marker_names: tuple[str, ...]


@dataclass(frozen=True)
class ModelDefinitions:
    marker_sets: tuple[MarkerSetDescription, ...] = ()
    rigid_bodies: tuple[RigidBodyDescription, ...] = ()
    skeletons: tuple[SkeletonDescription, ...] = ()
    skipped_types: tuple[int, ...] = ()  # datasets of other types (4.1 only: they carry sizes)

    def holdings(self) -> str:
        """What the stream describes, for error messages."""
        parts = [
            f"skeletons: {', '.join(s.name for s in self.skeletons) or 'none'}",
            f"rigid bodies: {', '.join(b.name for b in self.rigid_bodies) or 'none'}",
            f"marker sets: {', '.join(m.name for m in self.marker_sets) or 'none'}",
        ]
        return "; ".join(parts)


@dataclass(frozen=True)
class RigidBody:
    id: int
    position: np.ndarray  # (3,)
    orientation_xyzw: np.ndarray  # (4,)
    mean_error: float = 0.0
    params: int = 1

    @property
    def tracked(self) -> bool:
        return bool(self.params & 0x01)


@dataclass(frozen=True)
class Frame:
    frame_number: int
    marker_sets: dict[str, np.ndarray] = field(default_factory=dict)  # name → (n, 3)
    rigid_bodies: tuple[RigidBody, ...] = ()
    skeletons: dict[int, tuple[RigidBody, ...]] = field(default_factory=dict)  # id → bones
    labeled_markers: tuple[tuple[int, np.ndarray], ...] = ()
    timestamp: float = 0.0
    params: int = 0


# --- reading ---------------------------------------------------------------------------------


class _Reader:
    def __init__(self, data: bytes, what: str) -> None:
        self.data, self.pos, self.what = memoryview(data), 0, what

    def take(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > len(self.data):
            raise NatNetError(
                f"{self.what}: truncated at byte {self.pos} (needs {n} more, has "
                f"{len(self.data) - self.pos})"
            )
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out

    def unpack(self, s: struct.Struct) -> tuple:
        return s.unpack(self.take(s.size))

    def i32(self) -> int:
        return struct.unpack("<i", self.take(4))[0]

    def count(self, entry_bytes: int, name: str) -> int:
        n = self.i32()
        if n < 0 or n * entry_bytes > len(self.data) - self.pos:
            raise NatNetError(f"{self.what}: implausible {name} count {n} at byte {self.pos - 4}")
        return n

    def floats(self, n: int) -> np.ndarray:
        return np.frombuffer(self.take(4 * n), dtype="<f4").astype(np.float64)

    def cstr(self) -> str:
        end = bytes(self.data[self.pos :]).find(b"\0")
        if end < 0:
            raise NatNetError(f"{self.what}: unterminated string at byte {self.pos}")
        s = bytes(self.take(end)).decode("utf-8", "replace")
        self.pos += 1
        return s


def split_message(datagram: bytes) -> tuple[int, bytes]:
    """A datagram's message id and payload."""
    if len(datagram) < _HEADER.size:
        raise NatNetError(f"datagram of {len(datagram)} bytes is shorter than a NatNet header")
    msg_id, size = _HEADER.unpack_from(datagram)
    payload = datagram[_HEADER.size : _HEADER.size + size]
    if len(payload) != size:
        raise NatNetError(f"message {msg_id} declares {size} bytes but carries {len(payload)}")
    return msg_id, payload


def decode_server_info(payload: bytes) -> ServerInfo:
    if len(payload) < 264:
        raise NatNetError(f"NAT_SERVERINFO of {len(payload)} bytes (at least 264 expected)")
    name = payload[:256].split(b"\0", 1)[0].decode("utf-8", "replace")
    app, nat = tuple(payload[256:260]), tuple(payload[260:264])
    if len(payload) >= _SERVER_INFO.size:
        v = _SERVER_INFO.unpack_from(payload)
        return ServerInfo(name, app, nat, v[9], v[10], bool(v[11]), ".".join(map(str, v[12:16])))
    return ServerInfo(name, app, nat)


def _rigid_body_description(r: _Reader, version: tuple[int, int]) -> RigidBodyDescription:
    name, (bid, parent), offset = r.cstr(), struct.unpack("<ii", r.take(8)), r.floats(3)
    n = r.count(16, "rigid body marker")
    offsets = r.floats(3 * n).reshape(n, 3)
    labels = struct.unpack(f"<{n}i", r.take(4 * n))
    names = tuple(r.cstr() for _ in range(n)) if version >= (4, 0) else ()
    return RigidBodyDescription(
        name, bid, parent, tuple(offset), tuple(map(tuple, offsets)), labels, names
    )


def decode_model_definitions(payload: bytes, version: tuple[int, int]) -> ModelDefinitions:
    version = check_version(version)
    r = _Reader(payload, "NAT_MODELDEF")
    marker_sets, bodies, skeletons, skipped = [], [], [], []
    for _ in range(r.count(4, "dataset")):
        kind = r.i32()
        end = None
        if _sized(version):
            size = r.i32()
            end = r.pos + size
        if kind == TYPE_MARKER_SET:
            name = r.cstr()
            marker_sets.append(
                MarkerSetDescription(name, tuple(r.cstr() for _ in range(r.count(1, "marker"))))
            )
        elif kind == TYPE_RIGID_BODY:
            bodies.append(_rigid_body_description(r, version))
        elif kind == TYPE_SKELETON:
            name, sid = r.cstr(), r.i32()
            n = r.count(25, "bone")
            skeletons.append(
                SkeletonDescription(
                    name, sid, tuple(_rigid_body_description(r, version) for _ in range(n))
                )
            )
        elif end is not None:
            skipped.append(kind)
        else:
            raise NatNetError(
                f"NAT_MODELDEF: dataset type {kind} cannot be skipped in NatNet "
                f"{version[0]}.{version[1]} (no sizes before 4.1); only marker sets, rigid "
                "bodies and skeletons are read: leave force plates, devices and cameras out "
                "of Motive's streaming"
            )
        if end is not None:
            if r.pos > end:
                raise NatNetError(f"NAT_MODELDEF: dataset type {kind} overruns its size")
            r.pos = end
    return ModelDefinitions(tuple(marker_sets), tuple(bodies), tuple(skeletons), tuple(skipped))


def _rigid_bodies(r: _Reader, n: int) -> tuple[RigidBody, ...]:
    out = []
    for _ in range(n):
        v = r.unpack(_RIGID_BODY)
        out.append(RigidBody(v[0], np.array(v[1:4]), np.array(v[4:8]), v[8], v[9]))
    return tuple(out)


def decode_frame(payload: bytes, version: tuple[int, int]) -> Frame:
    version = check_version(version)
    sized = _sized(version)
    r = _Reader(payload, "NAT_FRAMEOFDATA")

    def section(entry_bytes: int, name: str) -> int:
        n = r.count(entry_bytes, name)
        if sized:
            r.i32()  # the section's byte size: entries are read one by one anyway
        return n

    frame_number = r.i32()
    marker_sets = {}
    for _ in range(section(5, "marker set")):
        name = r.cstr()
        n = r.count(12, "marker")
        marker_sets[name] = r.floats(3 * n).reshape(n, 3)
    r.take(12 * section(12, "other marker"))
    bodies = _rigid_bodies(r, section(_RIGID_BODY.size, "rigid body"))
    skeletons = {}
    for _ in range(section(8, "skeleton")):
        sid = r.i32()
        skeletons[sid] = _rigid_bodies(r, r.count(_RIGID_BODY.size, "bone"))
    if version >= (4, 1):
        for _ in range(section(12, "asset")):
            r.i32()
            _rigid_bodies(r, r.count(_RIGID_BODY.size, "asset rigid body"))
            r.take(_LABELED_MARKER.size * r.count(_LABELED_MARKER.size, "asset marker"))
    labeled = []
    for _ in range(section(_LABELED_MARKER.size, "labeled marker")):
        v = r.unpack(_LABELED_MARKER)
        labeled.append((v[0], np.array(v[1:4])))
    for what in ("force plate", "device"):
        for _ in range(section(8, what)):
            r.i32()
            for _ in range(r.count(4, f"{what} channel")):
                r.take(4 * r.count(4, f"{what} sample"))
    _timecode, _sub, timestamp = struct.unpack("<IId", r.take(16))
    r.take(24 + (8 if version >= (4, 1) else 0))  # camera and transmit ticks, precision time
    params = struct.unpack("<H", r.take(2))[0]
    r.take(4)  # end of data
    return Frame(frame_number, marker_sets, bodies, skeletons, tuple(labeled), timestamp, params)


# --- writing ---------------------------------------------------------------------------------


def message(msg_id: int, payload: bytes = b"") -> bytes:
    if len(payload) > 0xFFFF:
        raise NatNetError(f"message {msg_id}: payload of {len(payload)} bytes exceeds 65535")
    return _HEADER.pack(msg_id, len(payload)) + payload


def _cstr(s: str) -> bytes:
    return s.encode() + b"\0"


def encode_server_info(info: ServerInfo) -> bytes:
    group = [int(x) for x in info.multicast_group.split(".")]
    return message(
        NAT_SERVERINFO,
        _SERVER_INFO.pack(info.app_name.encode()[:255], *info.app_version, *info.natnet_version,
                          info.clock_frequency, info.data_port, int(info.multicast), *group),
    )  # fmt: skip


def _encode_rigid_body_description(d: RigidBodyDescription, version: tuple[int, int]) -> bytes:
    n = len(d.marker_offsets)
    out = _cstr(d.name) + struct.pack("<ii3fi", d.id, d.parent_id, *d.offset, n)
    out += np.asarray(d.marker_offsets, dtype="<f4").reshape(n, 3).tobytes()
    labels = d.marker_labels or (0,) * n
    out += struct.pack(f"<{n}i", *labels)
    if version >= (4, 0):
        names = d.marker_names or tuple(f"Marker{i + 1}" for i in range(n))
        out += b"".join(_cstr(s) for s in names)
    return out


def encode_model_definitions(model: ModelDefinitions, version: tuple[int, int]) -> bytes:
    version = check_version(version)
    datasets = [
        (TYPE_MARKER_SET, _cstr(m.name) + struct.pack("<i", len(m.marker_names))
         + b"".join(_cstr(s) for s in m.marker_names))
        for m in model.marker_sets
    ]  # fmt: skip
    datasets += [(TYPE_RIGID_BODY, _encode_rigid_body_description(b, version)) for b in model.rigid_bodies]  # fmt: skip
    datasets += [
        (TYPE_SKELETON, _cstr(s.name) + struct.pack("<ii", s.id, len(s.bones))
         + b"".join(_encode_rigid_body_description(b, version) for b in s.bones))
        for s in model.skeletons
    ]  # fmt: skip
    out = struct.pack("<i", len(datasets))
    for kind, body in datasets:
        out += struct.pack("<i", kind) + (struct.pack("<i", len(body)) if _sized(version) else b"")
        out += body
    return message(NAT_MODELDEF, out)


def _encode_rigid_bodies(bodies: Iterable[RigidBody]) -> bytes:
    return b"".join(
        _RIGID_BODY.pack(b.id, *np.asarray(b.position, np.float32),
                         *np.asarray(b.orientation_xyzw, np.float32), b.mean_error, b.params)
        for b in bodies
    )  # fmt: skip


def encode_frame(frame: Frame, version: tuple[int, int]) -> bytes:
    version = check_version(version)
    sized = _sized(version)

    def section(n: int, body: bytes) -> bytes:
        return struct.pack("<i", n) + (struct.pack("<i", len(body)) if sized else b"") + body

    out = struct.pack("<i", frame.frame_number)
    out += section(len(frame.marker_sets), b"".join(
        _cstr(name) + struct.pack("<i", len(m)) + np.asarray(m, "<f4").tobytes()
        for name, m in frame.marker_sets.items()))  # fmt: skip
    out += section(0, b"")  # other markers
    out += section(len(frame.rigid_bodies), _encode_rigid_bodies(frame.rigid_bodies))
    out += section(len(frame.skeletons), b"".join(
        struct.pack("<ii", sid, len(bones)) + _encode_rigid_bodies(bones)
        for sid, bones in frame.skeletons.items()))  # fmt: skip
    if version >= (4, 1):
        out += section(0, b"")  # assets
    out += section(len(frame.labeled_markers), b"".join(
        _LABELED_MARKER.pack(mid, *np.asarray(p, np.float32), 0.014, 0, 0.0)
        for mid, p in frame.labeled_markers))  # fmt: skip
    out += section(0, b"") + section(0, b"")  # force plates, devices
    out += struct.pack("<IId3Q", 0, 0, frame.timestamp, 0, 0, 0)
    if version >= (4, 1):
        out += struct.pack("<II", 0, 0)
    out += struct.pack("<Hi", frame.params, 0)
    return message(NAT_FRAMEOFDATA, out)


# --- skeletons -------------------------------------------------------------------------------


def bone_id(composite: int) -> int:
    """A skeleton bone's id inside its skeleton (frames carry skeleton id << 16 | bone id)."""
    return composite & 0xFFFF


def bone_positions(
    skeleton: SkeletonDescription, bones: Iterable[RigidBody], *, local: bool
) -> dict[str, np.ndarray]:
    """Each bone's world position by name; NaN where the bone (or, in local coordinates, a
    bone above it) was not tracked.

    In local coordinates a bone's position and orientation are relative to its parent bone's
    frame: R_world(b) = R_world(parent) R(b), p_world(b) = p_world(parent) + R_world(parent) p(b).
    """
    by_id = {bone_id(b.id): b for b in bones}
    world: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    lost = (np.full(3, np.nan), np.full((3, 3), np.nan))
    out = {}
    for d in _topological(skeleton):
        b = by_id.get(d.id)
        if b is None or not b.tracked or not np.all(np.isfinite(b.position)):
            world[d.id] = lost
        else:
            p, R = b.position, g.quaternion_to_matrix(b.orientation_xyzw)
            if local and d.parent_id in world:
                p_parent, R_parent = world[d.parent_id]
                p, R = p_parent + R_parent @ p, R_parent @ R
            world[d.id] = (p, R)
        out[d.name] = world[d.id][0]
    return out


def _topological(skeleton: SkeletonDescription) -> list[RigidBodyDescription]:
    ids = {b.id for b in skeleton.bones}
    done, order, pending = set(), [], list(skeleton.bones)
    while pending:
        ready = [b for b in pending if b.parent_id not in ids or b.parent_id in done]
        if not ready:
            names = ", ".join(b.name for b in pending)
            raise NatNetError(f"skeleton {skeleton.name!r}: bones {names} form a parent cycle")
        for b in ready:
            done.add(b.id)
            order.append(b)
        pending = [b for b in pending if b.id not in done]
    return order


# --- client ----------------------------------------------------------------------------------


class _Datagrams(asyncio.DatagramProtocol):
    """Replies go to `queue`; frames, on whichever socket they arrive, to the shared `frames`."""

    def __init__(self, frames: asyncio.Queue) -> None:
        self.queue: asyncio.Queue[bytes] = asyncio.Queue(maxsize=64)
        self.frames = frames

    def datagram_received(self, data: bytes, addr) -> None:
        q = self.frames if data[:2] == _FRAME_ID else self.queue
        if q.full():  # the reader fell behind: the oldest goes
            q.get_nowait()
        q.put_nowait(data)


_FRAME_ID = struct.pack("<H", NAT_FRAMEOFDATA)


class NatNetClient:
    """Receive Motive's stream: `connect()`, `model_definitions()`, then `async for frame in
    client.frames()`. Unicast unless `multicast` names a group (or True: the one the server
    announces)."""

    def __init__(
        self,
        server: str = "127.0.0.1",
        command_port: int = COMMAND_PORT,
        *,
        local_ip: str = "0.0.0.0",
        multicast: str | bool = False,
        data_port: int | None = None,
        timeout_s: float = 3.0,
        keepalive_s: float = 1.0,
    ) -> None:
        self.server, self.command_port, self.local_ip = server, command_port, local_ip
        self.multicast, self.data_port = multicast, data_port
        self.timeout_s, self.keepalive_s = timeout_s, keepalive_s
        self.info: ServerInfo | None = None
        self.frames_dropped = 0  # datagrams that did not parse
        self._command = self._data = None
        self._frames: asyncio.Queue[bytes] | None = None

    async def __aenter__(self) -> "NatNetClient":
        await self.connect()
        return self

    async def __aexit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        for t in (self._command, self._data):
            if t is not None:
                t[0].close()

    async def _request(self, msg: bytes, reply_id: int, what: str) -> bytes:
        transport, proto = self._command
        for _attempt in range(3):
            transport.sendto(msg, (self.server, self.command_port))
            deadline = time.monotonic() + self.timeout_s / 3
            while (left := deadline - time.monotonic()) > 0:
                try:
                    data = await asyncio.wait_for(proto.queue.get(), left)
                except TimeoutError:
                    break
                msg_id, payload = split_message(data)
                if msg_id == reply_id:
                    return payload
        raise TimeoutError(
            f"no {what} from the NatNet server at {self.server}:{self.command_port} within "
            f"{self.timeout_s:g} s: is Motive streaming (Edit > Settings > Streaming), and is "
            "the address its local interface?"
        )

    async def connect(self) -> ServerInfo:
        loop = asyncio.get_running_loop()
        self._frames = asyncio.Queue(maxsize=4096)
        self._command = await loop.create_datagram_endpoint(
            lambda: _Datagrams(self._frames), local_addr=(self.local_ip, 0), family=socket.AF_INET
        )
        self.info = decode_server_info(
            await self._request(message(NAT_CONNECT, b"Ping\0"), NAT_SERVERINFO, "NAT_SERVERINFO")
        )
        check_version(self.info.version)
        group = self.multicast if isinstance(self.multicast, str) else None
        if self.multicast is True:
            group = self.info.multicast_group
        if group:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(("", self.data_port or self.info.data_port))
            iface = socket.inet_aton(self.local_ip)  # 0.0.0.0: the interface the kernel picks
            sock.setsockopt(
                socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, socket.inet_aton(group) + iface
            )
            self._data = await loop.create_datagram_endpoint(
                lambda: _Datagrams(self._frames), sock=sock
            )
        else:
            self._data = await loop.create_datagram_endpoint(
                lambda: _Datagrams(self._frames),
                local_addr=(self.local_ip, self.data_port or 0),
                family=socket.AF_INET,
            )
        self._unicast = not group
        return self.info

    async def model_definitions(self) -> ModelDefinitions:
        payload = await self._request(message(NAT_REQUEST_MODELDEF), NAT_MODELDEF, "NAT_MODELDEF")
        return decode_model_definitions(payload, self.info.version)

    async def frames(self, idle_timeout_s: float | None = None) -> AsyncIterator[Frame]:
        """Frames as they come (from the data socket, or the command socket where a server
        answers there); a datagram that does not parse is counted in `frames_dropped`.
        Raises TimeoutError after `idle_timeout_s` without a frame."""
        last_keepalive, last_frame = 0.0, time.monotonic()
        while True:
            now = time.monotonic()
            if self._unicast and now - last_keepalive > self.keepalive_s:
                self._data[0].sendto(message(NAT_KEEPALIVE), (self.server, self.command_port))
                last_keepalive = now
            if idle_timeout_s is not None and now - last_frame > idle_timeout_s:
                raise TimeoutError(
                    f"no frame from the NatNet server at {self.server}:{self.command_port} for "
                    f"{idle_timeout_s:g} s (unicast: {self._unicast}): check Motive's streaming "
                    "transmission type and that live or playback is running"
                )
            try:
                data = await asyncio.wait_for(self._frames.get(), self.keepalive_s)
            except TimeoutError:
                continue
            last_frame = time.monotonic()
            try:
                msg_id, payload = split_message(data)
                if msg_id == NAT_FRAMEOFDATA:
                    yield decode_frame(payload, self.info.version)
            except NatNetError:
                self.frames_dropped += 1


# --- the actor and the object ----------------------------------------------------------------


def joint_of_bone(name: str) -> str | None:
    """The joint a Motive bone name stands for: "Hip", "Skel:Hip" and "Skel_Hip" are the Hip."""
    if name in JOINT:
        return name
    for sep in (":", "_"):
        rest = name.rpartition(sep)[2]
        if rest in JOINT:
            return rest
    return None


def _numbered(names: Iterable[str]) -> dict[int, int]:
    """Marker number (the digits a name ends with) → position in `names`."""
    out = {}
    for i, name in enumerate(names):
        m = re.search(r"(\d+)$", name)
        if m:
            out[int(m.group(1))] = i
    return out


@dataclass(frozen=True)
class Subject:
    """Which assets of a stream are the actor and the object, and how a frame becomes the
    service's 21 joints and 12 keypoints (metres, in the stream's axes)."""

    skeleton: SkeletonDescription
    bone_of_joint: tuple[str, ...]  # the description's bone name for each of JOINT_NAMES
    object_id: str
    local_keypoints: np.ndarray  # (12, 3) the instance's keypoints in the stream's axes
    body: RigidBodyDescription | None = None
    marker_set: str | None = None
    marker_order: tuple[int, ...] = ()
    local_bones: bool = True

    @classmethod
    def resolve(
        cls,
        model: ModelDefinitions,
        *,
        object_id: str,
        skeleton: str | None = None,
        object_body: str | None = None,
        object_markers: str | None = None,
        local_bones: bool = True,
        up_axis: str = "y",
    ) -> "Subject":
        """Pick the skeleton and the object by name (either may be left out when the stream
        has exactly one); every error names what the stream holds."""
        if up_axis not in ("y", "z"):
            raise ValueError(f"up_axis must be 'y' or 'z', got {up_axis!r}")
        if object_body is not None and object_markers is not None:
            raise ValueError(
                "give at most one of object_body (a rigid body) and object_markers (a marker "
                f"set); got object_body={object_body!r}, object_markers={object_markers!r}"
            )
        local = instance_model(object_id).keypoints  # raises for an unknown id
        if up_axis == "y":
            local = local @ g.R_ZUP_FROM_YUP  # = (Mᵀ p) per point: the body's axes turned Y up
        skel = _pick(model.skeletons, skeleton, "skeleton", model)
        bones = {}
        for b in skel.bones:
            j = joint_of_bone(b.name)
            if j is not None:
                bones.setdefault(j, b.name)
        missing = [j for j in JOINT_NAMES if j not in bones]
        if missing:
            raise ValueError(
                f"skeleton {skel.name!r} lacks bones {', '.join(missing)}; it has "
                f"{', '.join(b.name for b in skel.bones)} (Motive's baseline skeleton has all 21)"
            )
        kw = dict(
            skeleton=skel,
            bone_of_joint=tuple(bones[j] for j in JOINT_NAMES),
            object_id=object_id,
            local_keypoints=local,
            local_bones=local_bones,
        )
        if object_markers is None and (object_body is not None or model.rigid_bodies):
            return cls(body=_pick(model.rigid_bodies, object_body, "rigid body", model), **kw)
        ms = _pick(model.marker_sets, object_markers, "marker set", model)
        numbers = _numbered(ms.marker_names)
        wanted = range(1, NUM_KEYPOINTS + 1)
        if not set(wanted) <= set(numbers):
            raise ValueError(
                f"marker set {ms.name!r} has markers {', '.join(ms.marker_names)}; an object "
                f"needs markers numbered 1 to {NUM_KEYPOINTS}, one per keypoint in keypoint order"
            )
        return cls(marker_set=ms.name, marker_order=tuple(numbers[i] for i in wanted), **kw)

    @property
    def object_from(self) -> str:
        return f"rigid body {self.body.name}" if self.body else f"marker set {self.marker_set}"

    def read(self, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
        """(21, 3) joints and (12, 3) keypoints; NaN rows where tracking was lost."""
        bones = frame.skeletons.get(self.skeleton.id, ())
        pos = bone_positions(self.skeleton, bones, local=self.local_bones)
        human = np.stack([pos[name] for name in self.bone_of_joint])
        keypoints = np.full((NUM_KEYPOINTS, 3), np.nan)
        if self.body is not None:
            b = next((b for b in frame.rigid_bodies if b.id == self.body.id), None)
            if b is not None and b.tracked and np.all(np.isfinite(b.position)):
                R = g.quaternion_to_matrix(b.orientation_xyzw)
                keypoints = self.local_keypoints @ R.T + b.position
        else:
            markers = frame.marker_sets.get(self.marker_set)
            if markers is not None and len(markers) > max(self.marker_order):
                keypoints = markers[list(self.marker_order)].astype(np.float64)
        return human, keypoints


def _pick(items, name: str | None, kind: str, model: ModelDefinitions):
    if name is None:
        if len(items) == 1:
            return items[0]
        raise ValueError(
            f"the stream has {len(items)} {kind}s; name the one to use ({model.holdings()})"
        )
    for it in items:
        if it.name == name:
            return it
    raise ValueError(f"no {kind} {name!r} in the stream; {model.holdings()}")
