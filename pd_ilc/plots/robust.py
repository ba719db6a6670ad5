"""The robust certificate over its parameter box: the norm (and radius) at every point."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._files import storage_faults
from ..errors import ConfigError
from .figure_sets import _pyplot

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..analysis.robust import RobustCertificate


def _label(cert: RobustCertificate, i: int) -> str:
    return f"{cert.parameters.names[i]} [{cert.parameters.units[i]}]"


def plot_robust_certificate(cert: RobustCertificate, ax: Axes | None = None) -> list[Any]:
    """The norm of A(theta) over a 1-D or 2-D parameter box, the worst point marked.

    One parameter: the norm (s) and the spectral radius (o) against it, refined points
    filled, the worst point circled, a line at 1. Two parameters: every point coloured by
    its norm (a colour bar), the worst point circled, and where the points allow it the
    contour norm = 1. The axis search (any number of parameters):
    :func:`plot_axis_search`.

    Args:
        cert: a :class:`~pd_ilc.analysis.robust.RobustCertificate`.
        ax: the axes to draw on; default a new figure.

    Returns:
        The artists drawn (lines, or the scatter, contour and colour bar).

    Raises:
        ConfigError: the box has more than two parameters.
    """
    if cert.search == "axes":
        return plot_axis_search(cert, ax=ax)
    size = cert.parameters.size
    if size > 2:
        raise ConfigError(
            f"the robust certificate's plot shows 1 or 2 parameters, the box has {size} "
            f"({', '.join(cert.parameters.names)}); certify over two of them to plot it",
            name="parameters",
            value=size,
        )
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6.5, 4.0))
    points = sorted(cert.points, key=lambda p: p.values)
    values = np.array([p.values for p in points])
    norms = np.array([p.norm for p in points])
    worst = cert.worst.values
    handles: list[Any] = []
    if size == 1:
        x = values[:, 0]
        handles += ax.plot(x, norms, "s-", label="induced 2-norm")
        handles += ax.plot(x, [p.spectral_radius for p in points], "o--", label="spectral radius")
        refined = [p for p in points if p.refined]
        if refined:
            handles += ax.plot(
                [p.values[0] for p in refined], [p.norm for p in refined], "k.", label="refined"
            )
        handles += ax.plot([worst[0]], [cert.norm], "ro", mfc="none", ms=12, label="worst")
        handles.append(ax.axhline(1.0, color="k", lw=0.8))
        ax.set(xlabel=_label(cert, 0), ylabel=f"{cert.law}: norm and radius of A")
        ax.legend()
        return handles
    scatter = ax.scatter(values[:, 0], values[:, 1], c=norms, cmap="viridis", s=60)
    handles.append(scatter)
    handles.append(ax.figure.colorbar(scatter, ax=ax, label="induced 2-norm of A"))
    spread = np.ptp(values, axis=0)
    if len(points) >= 4 and norms.min() < 1.0 < norms.max() and np.all(spread > 0):
        handles.append(ax.tricontour(values[:, 0], values[:, 1], norms, levels=[1.0], colors="r"))
    handles += ax.plot([worst[0]], [worst[1]], "ro", mfc="none", ms=14, label="worst")
    ax.set(
        xlabel=_label(cert, 0), ylabel=_label(cert, 1), title=f"{cert.law}: worst {cert.norm:.4g}"
    )
    return handles


def plot_axis_search(cert: RobustCertificate, ax: Axes | None = None) -> list[Any]:
    """The axis search's findings: how far each parameter alone moves the norm.

    One row per parameter, largest effect on top: the norm at its low end (left bar) and
    its high end (right bar) minus the norm at the centre, the others at the centre; the
    title gives the centre's, the worse vertex's and the worst norm.

    Args:
        cert: a certificate of ``search="axes"``.
        ax: the axes to draw on; default a new figure.

    Returns:
        The bar containers drawn.

    Raises:
        ConfigError: the certificate is not of the axis search.
    """
    if cert.search != "axes":
        raise ConfigError(
            f"plot_axis_search shows an axis search, this certificate's search is "
            f"{cert.search!r}; use plot_robust_certificate",
            name="search",
            value=cert.search,
        )
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6.5, 0.6 + 0.3 * cert.parameters.size))
    centre = cert.points[0]  # the axis search evaluates the centre first
    at = {p.values: p.norm for p in cert.points}
    rows = []
    for i, item in enumerate(cert.parameters.ranges):
        ends = [
            (*centre.values[:i], end, *centre.values[i + 1 :]) for end in (item.low, item.high)
        ]
        low, high = (at.get(end, centre.norm) - centre.norm for end in ends)
        rows.append((max(abs(low), abs(high)), _label(cert, i), low, high))
    rows.sort()
    y = np.arange(len(rows))
    handles: list[Any] = [
        ax.barh(y, [r[2] for r in rows], color="tab:blue", label="at the low end"),
        ax.barh(y, [r[3] for r in rows], color="tab:orange", alpha=0.7, label="at the high end"),
    ]
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(y, [r[1] for r in rows], fontsize=7)
    vertex = [p for p in cert.points if not p.refined][-1]
    ax.set(
        xlabel="norm of A minus the centre's",
        title=f"{cert.law}: centre {centre.norm:.4g}, vertex {vertex.norm:.4g}, worst "
        f"{cert.norm:.4g}",
    )
    ax.legend(fontsize=7)
    return handles


def save_robust_figure(certificates: Mapping[str, RobustCertificate], path: str | Path) -> Path:
    """Write :func:`plot_robust_certificate` of each case side by side as a PNG file.

    A case of the axis search gets :func:`plot_axis_search`; one over more than two
    parameters on a grid gets a blank panel that says so.

    Args:
        certificates: case name -> its robust certificate.
        path: the PNG file to write.

    Returns:
        The path written.
    """
    plt = _pyplot()
    count = max(len(certificates), 1)
    rows = [c.parameters.size for c in certificates.values() if c.search == "axes"]
    height = max([4.0, *(0.8 + 0.25 * n for n in rows)])  # one bar row per parameter
    fig, axes = plt.subplots(1, count, figsize=(6.5 * count, height), squeeze=False)
    for ax, (name, cert) in zip(axes[0], certificates.items(), strict=False):
        if cert.search == "axes":
            plot_axis_search(cert, ax=ax)
            ax.set_title(f"{name}: worst norm {cert.norm:.4g}")
        elif cert.parameters.size <= 2:
            plot_robust_certificate(cert, ax=ax)
            ax.set_title(f"{name}: worst norm {cert.norm:.4g}")
        else:
            ax.set_axis_off()
            ax.set_title(f"{name}: {cert.parameters.size} parameters (no plot)")
    fig.tight_layout()
    with storage_faults(path):
        fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
