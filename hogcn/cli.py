"""`hogcn`: one command with subcommands. Every reporting command takes `--json` and then
prints exactly one JSON document on stdout (progress goes to stderr)."""

import argparse
import json
import os
import sys
from collections.abc import Sequence

from hogcn import bench, cmd_data, cmd_descriptors, cmd_model, cmd_natnet, cmd_serve, robot


class UsageError(Exception):
    """Bad input at the command line: printed as one line, exit status 2."""


def emit(doc: dict, *, as_json: bool, text: str) -> None:
    """Print a report: the JSON document with --json, else the human-readable text."""
    print(json.dumps(doc, indent=2, sort_keys=True) if as_json else text)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hogcn", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    cmd_descriptors.register(sub)
    cmd_data.register(sub)
    cmd_model.register(sub)
    cmd_serve.register(sub)
    cmd_natnet.register(sub)
    robot.register(sub)
    bench.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (UsageError, ValueError) as e:
        print(f"hogcn {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (`hogcn … | head`): not an error of ours.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
