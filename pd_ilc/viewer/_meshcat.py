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
