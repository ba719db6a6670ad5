"""Self-contained HTML of a history: it plays from ``file://`` with no network.

:func:`export_html` writes the learning page (:mod:`.page`: the scene beside the errors,
with its own controls); :func:`notebook_html` shows the same page inline in Jupyter;
:func:`scene_html` is meshcat's own static page of the live scene (:func:`.show_history`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .._files import atomic_write_text, make_folder
from ..errors import ConfigError
from ..ilc.history import History
from .page import learning_page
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
    """Write the learning page of a history (:func:`.page.learning_page`); return its path.

    Raises:
        ConfigError: ``out`` is not a ``.html`` file, or bad options / robot.
    """
    path = Path(out)
    if path.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(
            f"the HTML export must be written to a .html file, got {str(path)!r}",
            name="out",
            value=str(path),
        )
    html, _ = learning_page(history, robot, options)
    make_folder(path.parent)
    atomic_write_text(path, html)
    return path


def notebook_html(
    history: History,
    robot: VisualRobot | None = None,
    options: PlaybackOptions | None = None,
    *,
    height: int = 520,
) -> Any:
    """The learning page inline in a Jupyter cell (an ``IPython.display.HTML`` iframe).

    The page travels in the cell (``srcdoc``), so it plays with no server and stays in
    the saved notebook; display it as a cell's last value.

    Args:
        history: the run.
        robot: the robot to draw; default the one the history records.
        options: as for :func:`.page.learning_page`.
        height: height of the cell's frame [px].
    """
    from IPython.display import HTML

    page, _ = learning_page(history, robot, options)
    doc = page.replace("&", "&amp;").replace('"', "&quot;")
    return HTML(
        f'<div style="width: 100%; height: {int(height)}px; resize: vertical; overflow: hidden">'
        f'<iframe srcdoc="{doc}" style="width: 100%; height: 100%; border: none" '
        'sandbox="allow-scripts"></iframe></div>'
    )
