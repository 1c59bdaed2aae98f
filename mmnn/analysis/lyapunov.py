r"""Ultimate bounds of Theorem 1 (eqs. 38, 40, 41), checked against a run.

For each task axis, with :math:`Q = k_d - \lambda` (Assumption 3), the
leakage :math:`\sigma`, the bound :math:`\Sigma` on the approximation error
and the bound :math:`W` on the ideal weights:

.. math::

    |e_v| \le \frac{\sigma W^2/4 + \Sigma}{Q}                     \quad (38)

    \lVert\bar w\rVert \le \tfrac12 W + \sqrt{\tfrac14 W^2 + \Sigma/\sigma} \quad (40)

    |e| \le \frac{\sigma W^2/4 + \Sigma}{Q\lambda}                 \quad (41)

:math:`\Sigma` and :math:`W` are unknown in practice; they are estimated
from the run:

- :math:`\Sigma` as the largest :math:`|r - NN|` over the window, where
  :math:`r` is the true coupling (what the network approximates) and
  :math:`NN` the network's output — its residual approximation error;
- :math:`W` as the largest weight norm :math:`\lVert w(t)\rVert` reached.

Two remarks keep the check honest. (38) and (40) say where
:math:`\dot V < 0`; strictly, the error is ultimately bounded by the level
set of :math:`V` that contains the box they define,
:math:`|e_v| \le \sqrt{b_{38}^2 + b_{40}^2/\Gamma}`, which is reported too.
And with :math:`\sigma = 0` (no leakage) (40) is infinite: there is then no
bound on the weights, only on :math:`e_v` given the residual.

The ideal weights :math:`w^*` needed for :math:`\bar w = w^* - w` are
estimated by least squares of the true coupling on the recorded activations
over the window, taking the smallest-norm solution (truncated SVD, relative
cut-off 1e-6): the activations along one orbit are nearly collinear, and the
unregularised fit is dominated by huge cancelling weights no network would
approach.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..controllers.mini import assumption3_rate
from ..errors import InvalidParameter
from ..simulation import SimulationLog

#: Relative singular-value cut-off of the ideal-weight fit.
IDEAL_WEIGHTS_RCOND = 1e-6


@dataclass(frozen=True)
class LyapunovCheck:
    """Bounds and observations for one task axis.

    Attributes:
        axis: task axis name.
        Q: decay rate of Assumption 3 [1/s].
        lam: lambda [1/s].
        sigma: leakage [s/m].
        gain: adaptation gain Gamma.
        Sigma: estimated bound on the approximation error [m/s^2].
        W: estimated bound on the weights (largest norm reached).
        bound_38: ultimate bound on |e_v| [m/s].
        bound_40: ultimate bound on the weight error norm.
        bound_41: ultimate bound on |e| [m].
        bound_level_set: level-set bound on |e_v| [m/s].
        max_filtered_error: largest |e_v| over the window [m/s].
        max_error: largest |e| over the window [m].
        max_weight_error: largest norm of w* - w over the window.
        inside_38: whether max |e_v| <= bound_38.
        inside_40: whether max weight error <= bound_40.
        inside_41: whether max |e| <= bound_41.
    """

    axis: str
    Q: float
    lam: float
    sigma: float
    gain: float
    Sigma: float
    W: float
    bound_38: float
    bound_40: float
    bound_41: float
    bound_level_set: float
    max_filtered_error: float
    max_error: float
    max_weight_error: float
    inside_38: bool
    inside_40: bool
    inside_41: bool

    def to_dict(self) -> dict:
        """JSON-friendly dict (infinities as strings)."""
        return {
            k: (str(v) if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in asdict(self).items()
        }


def lyapunov_check(
    log: SimulationLog,
    coupling: np.ndarray,
    kp,
    kd,
    lam,
    sigma: float,
    gain,
    window: tuple[float, float],
    activations: np.ndarray | None = None,
) -> list[LyapunovCheck]:
    """Evaluate eqs. (38), (40), (41) for a run with the adaptive decoupler.

    Args:
        log: the run (with logged weights).
        coupling: true coupling residual per step, (steps, m) [m/s^2].
        kp: task stiffness per axis (or scalar) [1/s^2].
        kd: task damping per axis [1/s].
        lam: lambda per axis [1/s].
        sigma: leakage of the adaptation law [s/m].
        gain: adaptation gain per axis (or scalar).
        window: ``(start, stop)`` of the evaluation window [s].
        activations: network activations per step, (steps, n_units), to fit
            the ideal weights; without them the weight error is not checked.

    Raises:
        InvalidParameter: the gains violate Assumption 3 (no Q exists), or
            the log holds no weights.
    """
    m = len(log.task_axes)
    kp, kd, lam, gain = (
        np.broadcast_to(np.asarray(a, float), (m,)) for a in (kp, kd, lam, gain)
    )
    if log.weights is None:
        raise InvalidParameter("log", "no weights", "run with the adaptive decoupler")
    mask = log.window(*window)
    e = log.error[mask]
    e_dot = -log.xd[mask]  # the reference is held: d/dt (x_r - x) = -xd
    residual = (coupling - log.correction)[mask]
    w_mask = (log.weights_t >= window[0] - 1e-9) & (log.weights_t < window[1] - 1e-9)
    weights = log.weights  # (n_samples, n_units, m)
    w_star = None
    if activations is not None:
        phi = activations[mask]
        # Along one orbit the activations are nearly collinear, so plain least
        # squares returns huge cancelling weights; the ideal weights of
        # Assumption 4 are any that approximate the coupling, and the smallest
        # such (singular values below 1e-6 of the largest dropped) are the
        # honest choice for a bound on their norm.
        w_star, *_ = np.linalg.lstsq(phi, coupling[mask], rcond=IDEAL_WEIGHTS_RCOND)
    checks = []
    for k, axis in enumerate(log.task_axes):
        q_rate = assumption3_rate(float(kp[k]), float(kd[k]), float(lam[k]))
        filtered = e_dot[:, k] + lam[k] * e[:, k]
        big_sigma = float(np.max(np.abs(residual[:, k])))
        big_w = float(np.max(np.linalg.norm(weights[:, :, k], axis=1)))
        b38 = (sigma * big_w**2 / 4.0 + big_sigma) / q_rate
        b40 = (
            0.5 * big_w + math.sqrt(0.25 * big_w**2 + big_sigma / sigma)
            if sigma > 0
            else math.inf
        )
        b41 = b38 / lam[k]
        level = math.sqrt(b38**2 + b40**2 / gain[k]) if math.isfinite(b40) else math.inf
        if w_star is not None and np.any(w_mask):
            w_err = float(
                np.max(
                    np.linalg.norm(
                        w_star[:, k][None, :] - weights[w_mask, :, k], axis=1
                    )
                )
            )
        else:
            w_err = math.nan
        max_ev = float(np.max(np.abs(filtered)))
        max_e = float(np.max(np.abs(e[:, k])))
        checks.append(
            LyapunovCheck(
                axis=axis,
                Q=q_rate,
                lam=float(lam[k]),
                sigma=float(sigma),
                gain=float(gain[k]),
                Sigma=big_sigma,
                W=big_w,
                bound_38=b38,
                bound_40=b40,
                bound_41=float(b41),
                bound_level_set=level,
                max_filtered_error=max_ev,
                max_error=max_e,
                max_weight_error=w_err,
                inside_38=bool(max_ev <= b38),
                inside_40=bool(w_err <= b40) if math.isfinite(w_err) else False,
                inside_41=bool(max_e <= b41),
            )
        )
    return checks
