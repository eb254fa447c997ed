"""Start `hogcn serve` as a child process on a free loopback port and wait until it is ready:
what the benchmarks, the soak test and the replay client use."""

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Running:
    process: subprocess.Popen
    port: int

    @property
    def http(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def ws(self) -> str:
        return f"ws://127.0.0.1:{self.port}/stream"

    def rss_bytes(self) -> int:
        with open(f"/proc/{self.process.pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
        raise RuntimeError("no VmRSS")


def wait_ready(url: str, process: subprocess.Popen | None = None, timeout: float = 90.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if process is not None and process.poll() is not None:
            raise RuntimeError(f"the service exited with status {process.returncode} before ready")
        try:
            with urllib.request.urlopen(f"{url}/health/ready", timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            pass
        time.sleep(0.1)
    raise TimeoutError(f"{url} not ready after {timeout} s")


def session_processes(sid: int) -> list[int]:
    """Processes of session `sid` (Linux): a child started with `session=True` and everything it
    started, Ray's own processes and workers included."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rpartition(")")[2].split()
        except OSError:  # gone meanwhile
            continue
        if int(fields[3]) == sid:  # after the name: state, ppid, pgrp, session
            pids.append(int(stat.parent.name))
    return pids


@contextlib.contextmanager
def serve(
    *args: str,
    port: int | None = None,
    env: dict | None = None,
    quiet: bool = True,
    viewer: bool = False,
    ready_s: float = 90.0,
    stop_s: float = 10.0,
    session: bool = False,
) -> Iterator[Running]:
    """`hogcn serve [--no-viewer] --port P ARGS…` for the duration of the block, then SIGINT.

    `session`: the child leads a session of its own; if it has not exited `stop_s` after SIGINT,
    every process of that session is killed (`--engine ray` starts Ray's processes in it)."""
    port = port or free_port()
    cmd = [sys.executable, "-m", "hogcn", "serve", *([] if viewer else ["--no-viewer"]),
           "--port", str(port), "--log-level", "warning", *args]  # fmt: skip
    out = subprocess.DEVNULL if quiet else None
    p = subprocess.Popen(cmd, env={**os.environ, **(env or {})}, stdout=out, stderr=out,
                         start_new_session=session)  # fmt: skip
    try:
        wait_ready(f"http://127.0.0.1:{port}", p, timeout=ready_s)
        yield Running(p, port)
    finally:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(stop_s)
        except subprocess.TimeoutExpired:
            for pid in session_processes(p.pid) if session else [p.pid]:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            p.wait()
