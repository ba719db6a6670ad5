"""``python -m pd_ilc.viewer --serve``: the meshcat server process of :class:`MeshcatServer`.

Not a command for users (``pd-ilc play`` is): :class:`~pd_ilc.viewer.server.MeshcatServer`
starts it, reads the URLs it prints and stops it.
"""

from .server import _serve

raise SystemExit(_serve())
