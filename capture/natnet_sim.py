"""A stand-in for Motive: serves a take over NatNet on UDP, for trying the bridge without a lab.

It answers NAT_CONNECT with NAT_SERVERINFO and NAT_REQUEST_MODELDEF with the descriptions of a
skeleton "Actor" (21 bones named as Motive names them, ids 1–21), a rigid body "Object"
(pivot at the keypoints' centroid, axes the instance's local frame) and a marker set "Object"
(Marker1–Marker12 = the keypoints), and streams NAT_FRAMEOFDATA at the take's rate to every
client that registered with NAT_KEEPALIVE in the last 5 s (and, with `multicast_group`, to
that group). In unicast the take starts when the first client registers, so a client sees it
from its first frame. Positions are metres, Y up as Motive streams them by default. Bones carry
orientations (the actor's heading, turned a little per bone) so that local coordinates, the
bone's pose in its parent's frame, exercise the full composition, not just offsets.
Frames of the take that are not valid go out untracked (params 0, markers NaN). The take
loops; between loops the timestamp jumps by one second.
"""

import asyncio
import socket
import struct
import time

import numpy as np

from capture import geometry as g
from capture import natnet as nn
from capture.skeleton import JOINT, JOINT_NAMES, PARENTS
from capture.take import Take

SKELETON_ID, BODY_ID = 1, 100
KEEPALIVE_FOR_S = 5.0


def model_definitions(take: Take) -> nn.ModelDefinitions:
    first = int(np.flatnonzero(take.valid)[0]) if take.valid.any() else 0
    joints = g.zup_to_yup(take.skeleton[first].astype(np.float64))
    bones = tuple(
        nn.RigidBodyDescription(
            name, i + 1, PARENTS[i] + 1 if PARENTS[i] >= 0 else 0,
            tuple(joints[i] - (joints[PARENTS[i]] if PARENTS[i] >= 0 else 0.0)),
        )
        for i, name in enumerate(JOINT_NAMES)
    )  # fmt: skip
    markers = tuple(f"Marker{i + 1}" for i in range(take.object_keypoints.shape[1]))
    return nn.ModelDefinitions(
        marker_sets=(nn.MarkerSetDescription("Object", markers),),
        rigid_bodies=(nn.RigidBodyDescription("Object", BODY_ID, -1, (0.0, 0.0, 0.0)),),
        skeletons=(nn.SkeletonDescription("Actor", SKELETON_ID, bones),),
    )


def bone_rotations(joints_yup: np.ndarray) -> np.ndarray:
    """(21, 3, 3) world orientations: the heading from the hips about Y, bone i turned a further
    0.05·i rad about Y and 0.03·i rad about its own x (any consistent choice would do)."""
    across = joints_yup[JOINT["LThigh"]] - joints_yup[JOINT["RThigh"]]
    heading = np.arctan2(-across[2], across[0])
    i = np.arange(len(JOINT_NAMES))
    yaw = g.axis_angle_to_matrix(np.outer(heading + 0.05 * i, [0.0, 1.0, 0.0]))
    roll = g.axis_angle_to_matrix(np.outer(0.03 * i, [1.0, 0.0, 0.0]))
    return yaw @ roll


def frame_of(take: Take, f: int, number: int, timestamp: float, *, local: bool) -> nn.Frame:
    """Take frame `f` as Motive would stream it (Y up, metres)."""
    ok = bool(take.valid[f])
    joints = g.zup_to_yup(take.skeleton[f].astype(np.float64))
    ok_joints = ok and bool(np.isfinite(joints).all())
    R = bone_rotations(joints) if ok_joints else np.tile(np.eye(3), (len(JOINT_NAMES), 1, 1))
    bones = []
    for i in range(len(JOINT_NAMES)):
        p, Ri = joints[i], R[i]
        if local and PARENTS[i] >= 0:
            Rp = R[PARENTS[i]]
            p, Ri = Rp.T @ (joints[i] - joints[PARENTS[i]]), Rp.T @ R[i]
        q = g.matrix_to_quaternion(Ri)
        bones.append(nn.RigidBody((SKELETON_ID << 16) | (i + 1), p, q, 0.0, int(ok_joints)))
    keypoints = g.zup_to_yup(take.object_keypoints[f].astype(np.float64))
    pose = take.object_pose[f].astype(np.float64)
    ok_body = ok and bool(np.isfinite(pose).all())
    if ok_body:
        M = g.R_ZUP_FROM_YUP
        R_body = M.T @ g.quaternion_to_matrix(pose[3:]) @ M
        body = nn.RigidBody(BODY_ID, g.zup_to_yup(pose[:3]), g.matrix_to_quaternion(R_body))
    else:
        body = nn.RigidBody(BODY_ID, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), 0.0, 0)
    if not ok:
        keypoints = np.full_like(keypoints, np.nan)
    return nn.Frame(
        frame_number=number,
        marker_sets={"Object": keypoints},
        rigid_bodies=(body,),
        skeletons={SKELETON_ID: tuple(bones)},
        timestamp=timestamp,
    )


class _Commands(asyncio.DatagramProtocol):
    def __init__(self, sim: "MotiveSim") -> None:
        self.sim = sim

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        try:
            msg_id, _ = nn.split_message(data)
        except nn.NatNetError:
            return
        sim = self.sim
        if msg_id == nn.NAT_CONNECT:
            self.transport.sendto(nn.encode_server_info(sim.info), addr)
        elif msg_id == nn.NAT_REQUEST_MODELDEF:
            self.transport.sendto(nn.encode_model_definitions(sim.model, sim.version), addr)
        elif msg_id == nn.NAT_KEEPALIVE:
            sim.clients[addr] = time.monotonic()
        elif msg_id == nn.NAT_DISCONNECT:
            sim.clients.pop(addr, None)
        else:
            self.transport.sendto(nn.message(nn.NAT_UNRECOGNIZED_REQUEST), addr)


class MotiveSim:
    """`async with MotiveSim(take, port=0) as sim:` serves until the block ends; `sim.port` is
    the command port it bound."""

    def __init__(
        self,
        take: Take,
        *,
        host: str = "127.0.0.1",
        port: int = nn.COMMAND_PORT,
        version: tuple[int, int] = (4, 1),
        local_bones: bool = True,
        loops: int = 0,
        multicast_group: str | None = None,
        data_port: int = nn.DATA_PORT,
    ) -> None:
        self.take, self.host, self.port = take, host, port
        self.version, self.local_bones, self.loops = nn.check_version(version), local_bones, loops
        self.multicast_group, self.data_port = multicast_group, data_port
        self.model = model_definitions(take)
        self.info = nn.ServerInfo(
            "Motive", (3, 0, 0, 0), (*self.version, 0, 0), 1_000_000_000, data_port,
            multicast_group is not None, multicast_group or nn.MULTICAST_GROUP,
        )  # fmt: skip
        self.clients: dict[tuple, float] = {}
        self.frames_sent = 0
        self._tasks: list[asyncio.Task] = []

    async def __aenter__(self) -> "MotiveSim":
        loop = asyncio.get_running_loop()
        self._commands, _ = await loop.create_datagram_endpoint(
            lambda: _Commands(self), local_addr=(self.host, self.port), family=socket.AF_INET
        )
        self.port = self._commands.get_extra_info("sockname")[1]
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        if self.multicast_group:
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, struct.pack("b", 1))
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(self.host))
        sock.bind((self.host, 0))
        self._out = sock
        self._tasks.append(asyncio.create_task(self._stream()))
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()

    async def close(self) -> None:
        for t in self._tasks:
            t.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._commands.close()
        self._out.close()

    async def wait(self) -> None:
        """Until the last loop of the take has gone out (forever when loops is 0)."""
        await self._tasks[0]

    async def _stream(self) -> None:
        take, period = self.take, 1.0 / self.take.fps
        while not self.clients and not self.multicast_group:
            await asyncio.sleep(0.005)  # unicast: the take starts with the first client
        number, t0, loop = 1, time.monotonic(), 0
        timestamp = 0.0
        while self.loops == 0 or loop < self.loops:
            for f in range(take.num_frames):
                frame = frame_of(take, f, number, timestamp, local=self.local_bones)
                data = nn.encode_frame(frame, self.version)
                now = time.monotonic()
                for addr, seen in list(self.clients.items()):
                    if now - seen > KEEPALIVE_FOR_S:
                        del self.clients[addr]
                    else:
                        self._out.sendto(data, addr)
                if self.multicast_group:
                    self._out.sendto(data, (self.multicast_group, self.data_port))
                self.frames_sent += 1
                number += 1
                timestamp += period
                await asyncio.sleep(max(0.0, t0 + (number - 1) * period - time.monotonic()))
            loop += 1
            timestamp += 1.0
            t0 += 1.0
