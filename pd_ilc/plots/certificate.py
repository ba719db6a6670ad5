"""The convergence certificate of trial pairs: radius and norm of A_j, predicted vs observed."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._files import storage_faults
from .figure_sets import _pyplot

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..analysis.certificate import Certificate


def plot_certificate(
    certificates: Mapping[str, Certificate], axes: Sequence[Axes] | None = None
) -> list[Any]:
    """The certificates of several cases, trial pair by trial pair.

    First axes: radius (o) and induced 2-norm (s) of A_j per pair j -> j+1; second axes:
    the observed (o) and predicted (x) max |e| of trial j+1 [rad].

    Args:
        certificates: case name -> its :class:`~pd_ilc.analysis.certificate.Certificate`.
        axes: two axes to draw on; default a new figure with two.

    Returns:
        The lines drawn.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(1, 2, figsize=(11.0, 4.0))
    ax_rate, ax_err = axes[0], axes[1]
    lines: list[Any] = []
    for name, cert in certificates.items():
        j = [p.trial for p in cert.pairs]
        (line,) = ax_rate.plot(j, [p.spectral_radius for p in cert.pairs], "o-", label=name)
        colour = line.get_color()
        lines += [line, *ax_rate.plot(j, [p.norm for p in cert.pairs], "s--", color=colour)]
        observed = [(p.trial + 1, p.observed, p.predicted) for p in cert.pairs if p.observed]
        if observed:
            nxt, obs, pred = zip(*observed, strict=True)
            lines += ax_err.semilogy(nxt, obs, "o-", color=colour)
            lines += ax_err.semilogy(nxt, pred, "x:", color=colour)
    ax_rate.axhline(1.0, color="k", lw=0.8)
    ax_rate.set(xlabel="trial pair j -> j+1", ylabel="radius (o) and norm (s) of A_j")
    if certificates:
        ax_rate.legend()
    ax_err.set(xlabel="trial j+1", ylabel="max |e| [rad]: observed (o), predicted (x)")
    return lines


def save_certificate_figure(certificates: Mapping[str, Certificate], path: str | Path) -> Path:
    """Write :func:`plot_certificate` of ``certificates`` as a PNG file; return its path."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.0))
    plot_certificate(certificates, axes=axes)
    fig.tight_layout()
    with storage_faults(path):
        fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
