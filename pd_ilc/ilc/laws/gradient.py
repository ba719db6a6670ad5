"""Gradient (steepest-descent) ILC on the lifted model: ``u_{j+1} = u_j + gamma G^T Q e_j``.

``G^T Q e_j`` is minus the gradient of ``||e_{j+1}||_Q^2 / 2`` at ``u_j`` under the lifted
model (:mod:`pd_ilc.ilc.lifted`), computed by one adjoint sweep. The step ``gamma``:

- ``gamma="exact"`` (default): the exact line search of the lifted model,
  ``gamma = ||g||^2 / ||G g||_Q^2`` with ``g = G^T Q e_j`` (one forward sweep more), the
  step that minimises the model's ``||e_j - gamma G g||_Q^2``;
- a positive number: that fixed gamma [(N m)^2 / unit of Q e]; the lifted model converges
  monotonically for ``0 < gamma < 2 / ||Q^(1/2) G||^2``.

The weights, gains, linearisation and torque limit are those of
:class:`~pd_ilc.ilc.laws.model_based.ModelBasedLaw`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..._validation import FloatArray, shown
from ...errors import ArgumentTypeError, ConfigError
from ..lifted import LiftedModel
from .model_based import ModelBasedLaw


def gradient_step(
    model: LiftedModel, error: FloatArray, q_diag: FloatArray, step: float | str
) -> FloatArray:
    """The gradient-ILC change of feedforward ``gamma G^T Q e``.

    Args:
        model: the lifted model G of the next trial.
        error: (n_steps, 2 nv) the error (e, e') [rad, rad/s].
        q_diag: (2 nv,) the error weights per sample.
        step: ``"exact"`` (line search on the model) or a fixed gamma > 0.

    Returns:
        (n_steps, nv) the feedforward change [N m] (zeros for a zero error).
    """
    g = model.adjoint(q_diag * error)
    if isinstance(step, str):
        gg = model.apply(g)
        den = float(np.sum(q_diag * gg * gg))
        if den == 0.0:
            return np.zeros_like(g)
        return (float(np.sum(g * g)) / den) * g
    return float(step) * g


@dataclass(frozen=True, eq=False)
class GradientLaw(ModelBasedLaw):
    """Gradient ILC, ``u_{j+1} = u_j + gamma G^T Q e_j``; named ``"gradient"`` in the registry.

    G^T Q e_j is one adjoint sweep of the lifted model.

    Takes the arguments of :class:`~pd_ilc.ilc.laws.model_based.ModelBasedLaw`, and:

    Args:
        gamma: ``"exact"`` (the line search of the lifted model, default) or a fixed
            step > 0.
    """

    kind: ClassVar[str] = "gradient"

    gamma: float | str = "exact"
    name: str = kind

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_step(0)

    def _check_step(self, nv: int) -> None:
        rule = self.gamma
        if isinstance(rule, str):
            if rule != "exact":
                raise ConfigError(
                    f"gamma must be 'exact' or a positive number, got {rule!r}",
                    name="gamma",
                    value=rule,
                )
            return
        if isinstance(rule, bool) or not isinstance(rule, (int, float, np.number)):
            raise ArgumentTypeError(
                f"gamma must be 'exact' or a positive number, got {shown(rule)}",
                name="gamma",
                value=rule,
                expected="'exact' or a positive number",
            )
        if not np.isfinite(rule) or rule <= 0:
            raise ConfigError(
                f"gamma must be 'exact' or a positive number, got {rule!r}",
                name="gamma",
                value=rule,
            )

    def step(self, model: LiftedModel, error: FloatArray, nv: int) -> FloatArray:
        """The change gamma G^T Q e [N m]."""
        return gradient_step(model, error, self.q_diag(nv), self.gamma)

    def _weights(self) -> dict[str, Any]:
        rule = self.gamma
        return {**super()._weights(), "gamma": rule if isinstance(rule, str) else float(rule)}
