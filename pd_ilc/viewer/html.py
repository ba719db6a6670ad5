"""One self-contained HTML page of a history: it plays from ``file://`` with no network."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from ..ilc.history import History
from .playback import PlaybackOptions
from .robot import VisualRobot
from .scene import show_history
from .server import MeshcatServer


def scene_html(
    history: History | None,
    robot: VisualRobot | None = None,
    options: PlaybackOptions | None = None,
) -> str:
    """The standalone HTML page of a history (``None``: the same page with an empty scene).

    The page holds meshcat's JavaScript and the whole scene and animation inline; it plays
    from ``file://`` with no server and no network.
    """
    with MeshcatServer() as server:
        vis = server.visualizer()
        if history is not None:
            show_history(vis, history, robot, options)
        return str(vis.static_html())


def export_html(
    history: History,
    out: str | Path,
    robot: VisualRobot | None = None,
    options: PlaybackOptions | None = None,
) -> Path:
    """Write the standalone HTML page of a history (see :func:`scene_html`); return its path."""
    path = Path(out)
    if path.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(
            f"the HTML export must be written to a .html file, got {str(path)!r}",
            name="out",
            value=str(path),
        )
    html = scene_html(history, robot, options)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path
