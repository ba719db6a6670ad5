"""A meshcat server owned by its caller: loopback only, logged to a file, stopped after use.

The meshcat server is owned by :class:`MeshcatServer`, never by ``meshcat.Visualizer()``
itself: that one keeps the server's output in pipes nobody reads (it freezes after about
64 KB of tracebacks), listens on every interface and outlives its parent. Ours writes to a
log file, binds its web and ZeroMQ ports to 127.0.0.1 only, stops when its owner's context
ends, and stops by itself if its parent process dies. Its process runs this module
(``python -m pd_ilc.viewer --serve``).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from .._files import make_folder, storage_faults
from .._validation import positive_float
from ..errors import ViewerError
from ..ilc.history import History
from ._meshcat import import_meshcat
from .playback import PlaybackOptions
from .robot import VisualRobot
from .scene import SceneInfo, show_history

#: Loopback address every server port binds to.
LOOPBACK = "127.0.0.1"


class MeshcatServer:
    """A meshcat server process owned by the caller, bound to 127.0.0.1 only.

    Use it as a context manager; the process stops when the block ends (and by itself if
    this process dies). Its output goes to ``log_path``.

    Example:
        >>> with MeshcatServer() as server:  # doctest: +SKIP
        ...     vis = server.visualizer()
        ...     print(server.web_url)
    """

    def __init__(self, log_path: str | Path | None = None, *, startup_timeout: float = 30.0):
        """Prepare (not start) a server.

        Args:
            log_path: file for the server's output; default a temporary file.
            startup_timeout: how long to wait for the server to report its ports [s].
        """
        self.startup_timeout = positive_float(startup_timeout, "startup_timeout")
        self._log_given = log_path is not None
        self.log_path = Path(log_path) if log_path is not None else None
        self.process: subprocess.Popen[bytes] | None = None
        self.zmq_url = ""
        self.web_url = ""
        self._visualizers: list[Any] = []

    # context manager
    def __enter__(self) -> MeshcatServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def pid(self) -> int:
        """Process id of the server."""
        if self.process is None:
            raise ViewerError("the meshcat server is not running; call start() first")
        return int(self.process.pid)

    def start(self) -> MeshcatServer:
        """Start the server and wait until it reports its URLs.

        Raises:
            ViewerError: the server exited or did not report its URLs in time (the message
                holds the end of its log).
        """
        if self.process is not None:
            raise ViewerError("this meshcat server is already running")
        if self.log_path is None:
            with storage_faults(tempfile.gettempdir()):
                fd, name = tempfile.mkstemp(prefix="pd_ilc_meshcat_", suffix=".log")
            os.close(fd)
            self.log_path = Path(name)
        make_folder(self.log_path.parent)
        cmd = [
            sys.executable,
            "-m",
            "pd_ilc.viewer",
            "--serve",
            "--parent-pid",
            str(os.getpid()),
        ]
        with storage_faults(self.log_path):
            log = open(self.log_path, "wb")  # noqa: SIM115 - closed below, once started
        with log:
            self.process = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # Ctrl-C in a terminal reaches us, not the server
            )
        deadline = time.monotonic() + self.startup_timeout
        while time.monotonic() < deadline:
            text = self.log_path.read_text(encoding="utf-8", errors="replace")
            urls = dict(
                line.split("=", 1)
                for line in text.splitlines()
                if line.startswith(("zmq_url=", "web_url="))
            )
            if "zmq_url" in urls and "web_url" in urls:
                self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
                return self
            if self.process.poll() is not None:
                break
            time.sleep(0.05)
        tail = self.log_path.read_text(encoding="utf-8", errors="replace")[-2000:]
        self.stop()
        raise ViewerError(
            f"the meshcat server did not start within {self.startup_timeout:g} s; its log "
            f"{self.log_path} ends with:\n{tail}"
        )

    def visualizer(self) -> Any:
        """A ``meshcat.Visualizer`` connected to this server.

        Its window is built here rather than by ``meshcat.Visualizer(zmq_url=...)``, which
        prints a banner and leaks the first of the two ZeroMQ sockets it opens.
        """
        meshcat = import_meshcat()
        if self.process is None or self.process.poll() is not None:
            raise ViewerError("the meshcat server is not running; start it first")
        window = meshcat.visualizer.ViewerWindow.__new__(meshcat.visualizer.ViewerWindow)
        window.server_proc = None
        window.zmq_url = self.zmq_url
        window.web_url = self.web_url
        window.connect_zmq()
        vis = meshcat.Visualizer(window=window)
        self._visualizers.append(vis)
        return vis

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the server (SIGTERM, then SIGKILL after ``timeout`` [s]) and close sockets."""
        for vis in self._visualizers:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        self._visualizers.clear()
        proc, self.process = self.process, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout)


def _serve(argv: Sequence[str] | None = None) -> int:
    """Run a meshcat server bound to 127.0.0.1 (the child process of MeshcatServer)."""
    import tornado.ioloop

    zmqserver = import_meshcat().servers.zmqserver

    parser = argparse.ArgumentParser(prog="python -m pd_ilc.viewer")
    parser.add_argument("--serve", action="store_true", required=True)
    parser.add_argument("--parent-pid", type=int, default=0)
    args = parser.parse_args(argv)

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):  # type: ignore[name-defined]
        """meshcat's bridge, with its web port bound to 127.0.0.1 (meshcat binds all)."""

        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen

            def listen_loopback(port: int, **kwargs: Any) -> Any:
                return listen(port, address=LOOPBACK, **kwargs)

            app.listen = listen_loopback
            return app

    bridge = LoopbackBridge(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    loop = tornado.ioloop.IOLoop.current()

    def stop(*_: object) -> None:
        loop.add_callback_from_signal(loop.stop)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    if args.parent_pid:

        def check_parent() -> None:
            if os.getppid() != args.parent_pid:
                print("parent process gone; stopping", flush=True)
                loop.stop()

        tornado.ioloop.PeriodicCallback(check_parent, 500).start()
    bridge.run()
    print("stopped", flush=True)
    return 0


# -- high level -------------------------------------------------------------------------
@contextlib.contextmanager
def serve_history(
    history: History,
    robot: VisualRobot | None = None,
    options: PlaybackOptions | None = None,
    *,
    log_path: str | Path | None = None,
) -> Iterator[tuple[MeshcatServer, SceneInfo]]:
    """Serve a history live: start a server, draw the history, yield, stop the server.

    Yields:
        The server (``server.web_url`` is the page to open) and what was drawn.
    """
    with MeshcatServer(log_path) as server:
        vis = server.visualizer()
        info = show_history(vis, history, robot, options)
        yield server, info
