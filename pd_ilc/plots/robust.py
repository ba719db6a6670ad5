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
    contour norm = 1.

    Args:
        cert: a :class:`~pd_ilc.analysis.robust.RobustCertificate`.
        ax: the axes to draw on; default a new figure.

    Returns:
        The artists drawn (lines, or the scatter, contour and colour bar).

    Raises:
        ConfigError: the box has more than two parameters.
    """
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


def save_robust_figure(certificates: Mapping[str, RobustCertificate], path: str | Path) -> Path:
    """Write :func:`plot_robust_certificate` of each case side by side as a PNG file.

    A case over more than two parameters gets a blank panel that says so.

    Args:
        certificates: case name -> its robust certificate.
        path: the PNG file to write.

    Returns:
        The path written.
    """
    plt = _pyplot()
    count = max(len(certificates), 1)
    fig, axes = plt.subplots(1, count, figsize=(6.5 * count, 4.0), squeeze=False)
    for ax, (name, cert) in zip(axes[0], certificates.items(), strict=False):
        if cert.parameters.size <= 2:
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
