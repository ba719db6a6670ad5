"""The meshcat server's hygiene: loopback only, stopped after use or when its parent dies."""

from __future__ import annotations

import fcntl
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from pd_ilc.errors import ViewerError
from pd_ilc.viewer.server import MeshcatServer


def _ipv4_addresses() -> list[str]:
    """IPv4 addresses of this machine's interfaces other than loopback (SIOCGIFADDR)."""
    found = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _, name in socket.if_nameindex():
            try:
                packed = fcntl.ioctl(s.fileno(), 0x8915, struct.pack("256s", name[:15].encode()))
            except OSError:  # no IPv4 address on this interface
                continue
            addr = socket.inet_ntoa(packed[20:24])
            if not addr.startswith("127."):
                found.append(addr)
    return found


def _listening_addresses(port: int) -> set[str]:
    """Local IPv4 addresses with a listening TCP socket on ``port`` (from /proc/net/tcp)."""
    out = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        host, hexport = local.split(":")
        if state == "0A" and int(hexport, 16) == port:
            out.add(socket.inet_ntoa(struct.pack("<I", int(host, 16))))
    return out


def _refused(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=2.0):
            return False
    except ConnectionRefusedError:
        return True


def _ports(server: MeshcatServer) -> tuple[int, int]:
    web = int(re.search(r":(\d+)/", server.web_url).group(1))
    zmq = int(server.zmq_url.rsplit(":", 1)[1])
    return web, zmq


def test_server_answers_on_loopback_only_and_is_gone_after_stop(tmp_path):
    log = tmp_path / "meshcat.log"
    with MeshcatServer(log) as server:
        pid = server.pid
        web, zmq = _ports(server)
        assert server.web_url == f"http://127.0.0.1:{web}/static/"
        page = urllib.request.urlopen(server.web_url, timeout=5).read().decode()
        assert "meshcat" in page.lower()
        # both ports are bound to 127.0.0.1 and nothing else (meshcat alone binds 0.0.0.0)
        assert _listening_addresses(web) == {"127.0.0.1"}
        assert _listening_addresses(zmq) == {"127.0.0.1"}
        others = _ipv4_addresses()
        for addr in others:  # and another interface of this machine refuses them
            assert _refused(addr, web), f"web port {web} answers on {addr}"
            assert _refused(addr, zmq), f"ZeroMQ port {zmq} answers on {addr}"
        vis = server.visualizer()
        vis["probe"].set_transform(np.eye(4))  # the ZeroMQ side answers too
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert _refused("127.0.0.1", web)
    assert _listening_addresses(web) == set()
    assert "web_url=" in log.read_text()
    with pytest.raises(ViewerError, match="not running; start it first"):
        server.visualizer()


def test_server_stops_by_itself_when_its_parent_dies(tmp_path):
    script = (
        "import os, sys\n"
        "from pd_ilc.viewer.server import MeshcatServer\n"
        "s = MeshcatServer().start()\n"
        "print(s.web_url, flush=True)\n"
        "os._exit(0)\n"  # no clean-up at all: the parent just vanishes
    )
    out = subprocess.run(
        [sys.executable, "-W", "ignore", "-c", script],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    port = int(re.search(r":(\d+)/static", out.stdout).group(1))
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not _refused("127.0.0.1", port):
        time.sleep(0.1)
    assert _refused("127.0.0.1", port)


def test_cli_play_serves_the_history_and_ctrl_c_stops_it(results_dir):
    proc = subprocess.Popen(
        [sys.executable, "-W", "ignore", "-m", "pd_ilc.cli", "play", str(results_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        lines = []
        url = None
        deadline = time.monotonic() + 60
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if line.startswith("http://"):
                url = line.strip()
        assert url is not None, "".join(lines)
        assert url.startswith("http://127.0.0.1:")
        assert urllib.request.urlopen(url, timeout=5).status == 200
        pid_line = proc.stdout.readline()
        server_pid = int(re.search(r"server pid (\d+)", pid_line).group(1))
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, rest
    assert "stopping the meshcat server" in rest
    assert _refused("127.0.0.1", int(re.search(r":(\d+)/", url).group(1)))
    status = Path(f"/proc/{server_pid}/status")
    assert not status.exists() or "State:\tZ" in status.read_text()
