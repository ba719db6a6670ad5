"""Shared by the plot modules: axes to draw in, and the colours of trials and laws."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

#: law name -> (colour, marker, line style) of its curves, in every figure
LAW_STYLES: dict[str, tuple[Any, str, str]] = {
    "switched": ("C3", "o", "-"),
    "fixed": ("C0", "s", "-"),
    "pd-feedback": ("0.45", "x", ":"),
    "p-type": ("C2", "^", "--"),
    "d-type": ("C4", "v", "--"),
    "q-filtered": ("C1", "D", "-."),
    "q-switched": ("C5", "P", "-."),
}


def axes_for(n: int, axes: Sequence[Axes] | np.ndarray | None, ncols: int = 1) -> list[Axes]:
    """The first ``n`` of ``axes`` (flattened), or a new figure of n x ncols axes.

    Raises:
        ValueError: fewer than ``n`` axes were given.
    """
    import matplotlib.pyplot as plt

    if axes is not None:
        ax_list = list(np.ravel(np.asarray(axes, dtype=object)))
        if len(ax_list) < n:
            raise ValueError(f"need {n} axes, got {len(ax_list)}")
        return ax_list
    _, grid = plt.subplots(n, ncols, figsize=(7, 2.6 * n), sharex=True, squeeze=False)
    return list(grid.ravel())


def trial_colours(n: int) -> list[Any]:
    """The colours of n trials: viridis from 0 to 0.9 (the viewer uses the same scale)."""
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("viridis")
    return [cmap(x) for x in np.linspace(0.0, 0.9, max(n, 1))]


def law_style(name: str, index: int) -> tuple[Any, str, str]:
    """(colour, marker, line style) of a law's curves; unknown names by their index."""
    return LAW_STYLES.get(name, (f"C{(index + 6) % 10}", "o", "-"))
