"""`hogcn natnet`: bridge a live OptiTrack Motive stream (NatNet) to the service's WS /stream.
`hogcn natnet-sim`: a stand-in for Motive that serves a take over NatNet (capture/natnet_sim.py)."""

import argparse
import sys
from pathlib import Path


def _address(text: str) -> tuple[str, int]:
    from capture.natnet import COMMAND_PORT

    host, sep, port = text.rpartition(":")
    if not sep:
        return text, COMMAND_PORT
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"port must be 1–65535, got {port!r} in {text!r}")
    return host, int(port)


def _version(text: str) -> tuple[int, int]:
    from capture.natnet import NatNetError, check_version

    try:
        major, minor = (int(x) for x in text.split(".")[:2])
        return check_version((major, minor))
    except (ValueError, NatNetError) as e:
        raise argparse.ArgumentTypeError(f"NatNet version {text!r}: {e}") from None


def register(sub) -> None:
    p = sub.add_parser(
        "natnet",
        help="forward a live Motive stream (NatNet) to the service",
        description="Receive OptiTrack Motive's NatNet stream (versions 3.0–4.1, unicast or "
        "multicast), map the skeleton's bones to the 21 joints and a rigid body or a marker "
        "set of 12 to the object, and stream the frames to the service's WS /stream. "
        "Predictions come back in Motive's axes and metres; they are printed as JSON lines "
        "(or written to --out), and latency statistics come at the end.",
    )
    p.add_argument("--server", default="ws://127.0.0.1:8000/stream", help="the service's URL")
    p.add_argument(
        "--natnet-server", type=_address, default=("127.0.0.1", 1510), metavar="HOST[:PORT]",
        help="Motive's address and command port (default 127.0.0.1:1510)",
    )  # fmt: skip
    p.add_argument("--object", required=True, dest="object_id", help="instance id, e.g. box8")
    p.add_argument("--skeleton", help="the skeleton asset (default: the only one streamed)")
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--object-body",
        help="the object's rigid body: pivot at the keypoints' centroid, axes the instance's "
        "local frame (default: the only rigid body streamed)",
    )
    src.add_argument("--object-markers", help="a marker set of 12 markers numbered 1..12")
    p.add_argument(
        "--bone-coordinates", choices=("local", "global"), default="local",
        help="Motive's streaming setting 'Skeleton Coordinates' (default local)",
    )  # fmt: skip
    p.add_argument("--up-axis", choices=("y", "z"), default="y", help="Motive's up axis")
    p.add_argument(
        "--multicast", nargs="?", const=True, default=False, metavar="GROUP",
        help="join the multicast group (default: the one Motive announces); unicast otherwise",
    )  # fmt: skip
    p.add_argument("--data-port", type=int, default=None, help="(default: what Motive announces)")
    p.add_argument("--local-ip", default="0.0.0.0", help="the interface to receive on")
    p.add_argument("--duration", type=float, default=None, help="seconds, then stop")
    p.add_argument("--frames", type=int, default=None, help="frames, then stop")
    p.add_argument(
        "--idle-timeout", type=float, default=10.0, help="give up after this long without a frame"
    )
    p.add_argument("--token", default=None, help="the service's API key")
    p.add_argument("--out", type=Path, default=None, help="write replies here (JSON lines)")
    p.add_argument("--quiet", action="store_true", help="do not print the replies")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON document")
    p.set_defaults(run=run)

    s = sub.add_parser(
        "natnet-sim",
        help="serve a take over NatNet, as Motive would (for trying `hogcn natnet`)",
        description="Answer NatNet's connect and model-definition requests and stream a take's "
        "frames at their rate to clients that register with keep-alives (and to a multicast "
        "group with --multicast): skeleton 'Actor', rigid body 'Object', marker set 'Object'.",
    )
    s.add_argument("take", type=Path, help="a take (.npz)")
    s.add_argument("--host", default="127.0.0.1")
    s.add_argument("--port", type=int, default=1510, help="command port (default 1510)")
    s.add_argument("--natnet-version", type=_version, default=(4, 1), metavar="3.0|3.1|4.0|4.1")
    s.add_argument("--bone-coordinates", choices=("local", "global"), default="local")
    s.add_argument("--loops", type=int, default=0, help="times through the take (0: forever)")
    s.add_argument("--multicast", default=None, metavar="GROUP", help="also send to this group")
    s.set_defaults(run=run_sim)


def run(args: argparse.Namespace) -> int:
    import asyncio
    import json

    from websockets.exceptions import ConnectionClosed

    from capture.natnet import NatNetClient
    from hogcn.cli import UsageError, emit
    from server.natnet_bridge import bridge

    for flag, v in (("--duration", args.duration), ("--idle-timeout", args.idle_timeout)):
        if v is not None and not v > 0:
            raise UsageError(f"{flag} must be > 0 seconds, got {v}")
    if args.frames is not None and args.frames < 1:
        raise UsageError(f"--frames must be ≥ 1, got {args.frames}")
    host, port = args.natnet_server
    client = NatNetClient(
        host, port, local_ip=args.local_ip, multicast=args.multicast, data_port=args.data_port
    )
    out = open(args.out, "w") if args.out else None  # noqa: SIM115

    def on_reply(reply: dict) -> None:
        line = json.dumps(reply)
        if out:
            out.write(line + "\n")
        if not args.quiet and not args.json:
            print(line, flush=True)

    try:
        result = asyncio.run(
            bridge(args.server, client, object_id=args.object_id, skeleton=args.skeleton,
                   object_body=args.object_body, object_markers=args.object_markers,
                   local_bones=args.bone_coordinates == "local", up_axis=args.up_axis,
                   token=args.token, duration_s=args.duration, max_frames=args.frames,
                   idle_timeout_s=args.idle_timeout, on_reply=on_reply)
        )  # fmt: skip
    except TimeoutError as e:  # Motive silent (its message says what to check)
        print(f"hogcn natnet: error: {e}", file=sys.stderr)
        return 1
    except ConnectionClosed as e:
        print(f"hogcn natnet: error: the service closed the stream ({e})", file=sys.stderr)
        return 1
    except OSError as e:  # the service is not there, or refused the stream
        print(f"hogcn natnet: error: cannot reach {args.server}: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        if out:
            out.close()
    doc = result.summary() | {"server": args.server, "natnet_server": f"{host}:{port}"}
    emit(doc, as_json=args.json, text="\n".join(f"{k}: {v}" for k, v in doc.items()))
    return 0


def run_sim(args: argparse.Namespace) -> int:
    import asyncio

    from capture.natnet_sim import MotiveSim
    from capture.take import load

    take = load(args.take)

    async def main() -> None:
        async with MotiveSim(take, host=args.host, port=args.port, version=args.natnet_version,
                             local_bones=args.bone_coordinates == "local", loops=args.loops,
                             multicast_group=args.multicast) as sim:  # fmt: skip
            v = ".".join(map(str, args.natnet_version))
            print(
                f"hogcn natnet-sim: NatNet {v} on {args.host}:{sim.port}, {take.num_frames} "
                f"frames at {take.fps:g} Hz ({args.take.name}; Ctrl-C to stop)",
                file=sys.stderr, flush=True,
            )  # fmt: skip
            await sim.wait()

    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        return 130
    return 0
