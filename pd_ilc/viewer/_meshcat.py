"""The one import of meshcat (inside a function, so importing pd_ilc never loads it)."""

from __future__ import annotations

import warnings
from typing import Any


def import_meshcat() -> Any:
    """Import meshcat (and the submodules used here), silencing pyzmq's DeprecationWarning.

    meshcat 0.3.2 imports ``zmq.eventloop.ioloop``, deprecated since pyzmq 17.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=".*zmq.*")
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.servers.zmqserver
    return meshcat


def pack_command(command: Any) -> bytes:
    """The msgpack bytes of a meshcat command.

    What the meshcat server forwards and stores, and what the viewer's
    ``handle_command_bytearray`` reads.
    """
    import umsgpack

    return bytes(umsgpack.packb(command.lower()))


def viewer_javascript() -> str:
    """The meshcat viewer bundle (``main.min.js``: three.js and the viewer), shipped with it."""
    from pathlib import Path

    meshcat = import_meshcat()
    return (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(
        encoding="utf-8"
    )
