"""NatNet: messages against byte layouts packed by hand from the protocol's description, the
stand-in Motive on loopback, and the mapping of bones and the object to the service's arrays."""

import asyncio
import struct

import numpy as np
import pytest

from capture import geometry as g
from capture import natnet as nn
from capture.natnet_sim import MotiveSim, frame_of, model_definitions
from capture.skeleton import JOINT_NAMES
from capture.synth.synthesize import dataset_specs, synthesize_take

VERSIONS = [(3, 0), (3, 1), (4, 0), (4, 1)]


@pytest.fixture(scope="module")
def take():
    spec = next(s for s in dataset_specs(60, seed=5) if s.object_id.startswith("box"))
    return synthesize_take(spec, seed=5)


def _rb(id_, pos, quat, err=0.001, params=1) -> bytes:
    return struct.pack("<i3f4ffH", id_, *pos, *quat, err, params)


def _hand_frame(version) -> bytes:
    """One marker set of 2 markers, one rigid body, one skeleton of 2 bones, one labeled
    marker, packed field by field as the protocol describes (sizes after counts in 4.1)."""
    sized = version >= (4, 1)

    def section(n, body):
        return struct.pack("<i", n) + (struct.pack("<i", len(body)) if sized else b"") + body

    p = struct.pack("<i", 4242)
    p += section(1, b"Box\0" + struct.pack("<i6f", 2, 1, 2, 3, 4, 5, 6))
    p += section(1, struct.pack("<3f", 9, 9, 9))  # one unlabelled marker
    p += section(1, _rb(7, (0.5, 1.0, -0.25), (0, 0, 0, 1)))
    skel = struct.pack("<ii", 3, 2) + _rb(3 << 16 | 1, (0, 1, 0), (0, 0, 0, 1))
    skel += _rb(3 << 16 | 2, (0, 0.5, 0), (0, 0, 0, 1), params=0)
    p += section(1, skel)
    if sized:
        p += section(0, b"")  # assets
    p += section(1, struct.pack("<i3ffHf", 65537, 1.5, 2.5, 3.5, 0.014, 0, 0.0002))
    p += section(1, struct.pack("<iii2f", 1, 1, 2, 10.0, 20.0))  # a force plate, 1 channel
    p += section(0, b"")  # devices
    p += struct.pack("<IId3Q", 1, 2, 12.5, 3, 4, 5)
    if sized:
        p += struct.pack("<II", 6, 7)
    p += struct.pack("<Hi", 1, 0)
    return struct.pack("<HH", nn.NAT_FRAMEOFDATA, len(p)) + p


@pytest.mark.parametrize("version", VERSIONS)
def test_frame_bytes_packed_by_hand_decode(version):
    msg_id, payload = nn.split_message(_hand_frame(version))
    assert msg_id == nn.NAT_FRAMEOFDATA
    f = nn.decode_frame(payload, version)
    assert f.frame_number == 4242 and f.timestamp == 12.5 and f.params == 1
    np.testing.assert_array_equal(f.marker_sets["Box"], [[1, 2, 3], [4, 5, 6]])
    (body,) = f.rigid_bodies
    assert body.id == 7 and body.tracked
    np.testing.assert_allclose(body.position, [0.5, 1.0, -0.25])
    bones = f.skeletons[3]
    assert [nn.bone_id(b.id) for b in bones] == [1, 2]
    assert bones[0].tracked and not bones[1].tracked
    assert f.labeled_markers[0][0] == 65537
    # The encoder writes the same layout (it leaves out unlabelled markers and force plates).
    again = nn.decode_frame(nn.split_message(nn.encode_frame(f, version))[1], version)
    np.testing.assert_array_equal(again.marker_sets["Box"], f.marker_sets["Box"])
    np.testing.assert_array_equal(again.skeletons[3][1].position, bones[1].position)
    assert (again.frame_number, again.timestamp, again.rigid_bodies[0].id) == (4242, 12.5, 7)


def test_a_frame_decoded_with_the_wrong_version_fails_with_the_byte_position():
    _, payload = nn.split_message(_hand_frame((4, 1)))
    with pytest.raises(nn.NatNetError, match=r"NAT_FRAMEOFDATA: .*(byte|count)"):
        nn.decode_frame(payload, (3, 1))
    with pytest.raises(nn.NatNetError, match="truncated at byte"):
        nn.decode_frame(payload[:60], (4, 1))
    with pytest.raises(nn.NatNetError, match=r"NatNet version 2\.9 is not supported"):
        nn.decode_frame(payload, (2, 9))
    with pytest.raises(nn.NatNetError, match="declares 9 bytes but carries 1"):
        nn.split_message(struct.pack("<HH", 7, 9) + b"x")


@pytest.mark.parametrize("version", VERSIONS)
def test_model_definitions_round_trip_and_match_the_hand_layout(version, take):
    model = model_definitions(take)
    back = nn.decode_model_definitions(
        nn.split_message(nn.encode_model_definitions(model, version))[1], version
    )
    assert [b.name for b in back.skeletons[0].bones] == list(JOINT_NAMES)
    assert (
        back.rigid_bodies[0].name == "Object" and back.marker_sets[0].marker_names[11] == "Marker12"
    )
    np.testing.assert_allclose(
        back.skeletons[0].bones[1].offset, model.skeletons[0].bones[1].offset, atol=1e-6
    )
    # A rigid body description by hand: name, id, parent, offset, 1 marker (offset, label, name).
    body = b"Chair\0" + struct.pack("<ii3fi3fi", 5, -1, 0.1, 0.2, 0.3, 1, 0.0, 0.1, 0.0, 0)
    if version >= (4, 0):
        body += b"Marker1\0"
    head = struct.pack("<ii", 1, nn.TYPE_RIGID_BODY)
    if version >= (4, 1):
        head += struct.pack("<i", len(body))
    (rb,) = nn.decode_model_definitions(head + body, version).rigid_bodies
    assert (rb.name, rb.id, rb.parent_id) == ("Chair", 5, -1)
    assert rb.marker_names == (("Marker1",) if version >= (4, 0) else ())


def test_unknown_dataset_types_are_skipped_only_where_sizes_allow():
    force_plate = struct.pack("<ii", 3, 8) + b"\0" * 8
    assert nn.decode_model_definitions(
        struct.pack("<i", 1) + force_plate, (4, 1)
    ).skipped_types == (3,)
    with pytest.raises(nn.NatNetError, match=r"dataset type 3 cannot be skipped in NatNet 3\.1"):
        nn.decode_model_definitions(struct.pack("<ii", 1, 3) + b"\0" * 8, (3, 1))


@pytest.mark.parametrize("local", [True, False])
def test_bones_in_local_or_global_coordinates_give_the_takes_joints(take, local):
    model = model_definitions(take)
    for f in (0, take.num_frames // 2, take.num_frames - 1):
        frame = frame_of(take, f, f + 1, f / take.fps, local=local)
        if local:  # local positions really are relative: the Ab sits ~0.1 m from its parent
            assert np.linalg.norm(frame.skeletons[1][1].position) < 0.3
        pos = nn.bone_positions(model.skeletons[0], frame.skeletons[1], local=local)
        joints = np.stack([pos[j] for j in JOINT_NAMES])
        np.testing.assert_allclose(joints, g.zup_to_yup(take.skeleton[f]), atol=1e-5)


def test_local_coordinates_read_as_global_are_wrong(take):
    """The setting matters: reading local bones as global misplaces every joint but the Hip."""
    model = model_definitions(take)
    frame = frame_of(take, 0, 1, 0.0, local=True)
    pos = nn.bone_positions(model.skeletons[0], frame.skeletons[1], local=False)
    assert np.linalg.norm(pos["Head"] - g.zup_to_yup(take.skeleton[0])[4]) > 0.5


@pytest.mark.parametrize("source", ["body", "markers"])
def test_subject_reads_the_object_from_a_rigid_body_or_a_marker_set(take, source):
    model = model_definitions(take)
    kw = {"object_body": "Object"} if source == "body" else {"object_markers": "Object"}
    subject = nn.Subject.resolve(model, object_id=take.meta.object, **kw)
    f = take.num_frames // 3
    human, keypoints = subject.read(frame_of(take, f, 1, 0.0, local=True))
    np.testing.assert_allclose(human, g.zup_to_yup(take.skeleton[f]), atol=1e-5)
    np.testing.assert_allclose(keypoints, g.zup_to_yup(take.object_keypoints[f]), atol=1e-4)


def test_subject_errors_name_what_the_stream_holds(take):
    model = model_definitions(take)
    with pytest.raises(
        ValueError,
        match=r"no rigid body 'Chair' in the stream; skeletons: Actor; rigid bodies: Object",
    ):
        nn.Subject.resolve(model, object_id="box7", object_body="Chair")
    with pytest.raises(ValueError, match="object 'box99' is not in the catalogue"):
        nn.Subject.resolve(model, object_id="box99")
    short = nn.SkeletonDescription("Actor", 1, model.skeletons[0].bones[:19])
    with pytest.raises(ValueError, match="skeleton 'Actor' lacks bones LToe, RToe"):
        nn.Subject.resolve(nn.ModelDefinitions(skeletons=(short,)), object_id="box7")
    named = tuple(
        nn.RigidBodyDescription(f"Skel:{b.name}", b.id, b.parent_id)
        for b in model.skeletons[0].bones
    )
    prefixed = nn.ModelDefinitions(
        rigid_bodies=model.rigid_bodies, skeletons=(nn.SkeletonDescription("Skel", 1, named),)
    )
    assert nn.Subject.resolve(prefixed, object_id="box7").bone_of_joint[0] == "Skel:Hip"


def test_an_untracked_frame_reads_as_lost(take):
    model = model_definitions(take)
    subject = nn.Subject.resolve(model, object_id="box7")
    frame = frame_of(take, 0, 1, 0.0, local=True)
    lost = nn.Frame(1, skeletons={1: tuple(
        nn.RigidBody(b.id, b.position, b.orientation_xyzw, 0.0, 0 if i == 6 else 1)
        for i, b in enumerate(frame.skeletons[1]))},
        rigid_bodies=(nn.RigidBody(100, np.zeros(3), np.array([0, 0, 0, 1.0]), 0.0, 0),))  # fmt: skip
    human, keypoints = subject.read(lost)
    assert np.isnan(keypoints).all()
    # LUArm lost: it and, in local coordinates, the bones below it (LFArm, LHand).
    assert [JOINT_NAMES[i] for i in np.flatnonzero(np.isnan(human).any(axis=1))] == [
        "LUArm",
        "LFArm",
        "LHand",
    ]


@pytest.mark.parametrize("version", [(3, 0), (4, 1)])
def test_client_and_stand_in_motive_on_loopback(take, version):
    async def main():
        async with MotiveSim(take, port=0, version=version, loops=1) as sim:
            client = nn.NatNetClient("127.0.0.1", sim.port, local_ip="127.0.0.1", timeout_s=2)
            async with client:
                assert client.info.version == version and client.info.app_name == "Motive"
                model = await client.model_definitions()
                subject = nn.Subject.resolve(model, object_id=take.meta.object)
                got = []
                async for frame in client.frames(idle_timeout_s=3):
                    got.append((frame.frame_number, *subject.read(frame)))
                    if len(got) == 24:
                        break
        return got

    got = asyncio.run(main())
    numbers = [n for n, *_ in got]
    assert numbers == sorted(numbers) and len(set(numbers)) == 24
    for n, human, keypoints in got:
        np.testing.assert_allclose(human, g.zup_to_yup(take.skeleton[n - 1]), atol=1e-5)
        np.testing.assert_allclose(keypoints, g.zup_to_yup(take.object_keypoints[n - 1]), atol=1e-4)


def test_client_times_out_with_a_message_when_nothing_answers():
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as quiet:
        quiet.bind(("127.0.0.1", 0))
        port = quiet.getsockname()[1]

        async def main():
            async with nn.NatNetClient("127.0.0.1", port, local_ip="127.0.0.1", timeout_s=0.6):
                pass

        with pytest.raises(
            TimeoutError, match=rf"no NAT_SERVERINFO from the NatNet server at 127.0.0.1:{port}"
        ):
            asyncio.run(main())


def test_multicast_on_loopback(take):
    """Frames by multicast only: no keep-alive registers the client for unicast."""
    from server.launch import free_port

    async def main():
        async with MotiveSim(
            take, port=0, multicast_group="239.255.42.99", data_port=free_port()
        ) as sim:
            client = nn.NatNetClient("127.0.0.1", sim.port, local_ip="127.0.0.1", multicast=True)
            async with client:
                assert client.info.multicast and client.info.data_port == sim.data_port
                numbers = []
                async for frame in client.frames(idle_timeout_s=3):
                    numbers.append(frame.frame_number)
                    if len(numbers) == 10:
                        break
            return numbers, dict(sim.clients)

    numbers, registered = asyncio.run(main())
    assert len(numbers) == 10 and registered == {}
