r"""Ultimate bounds of Theorem 1 (eqs. 38, 40, 41), checked against a run.

For each task axis, with :math:`Q = k_d - \lambda` (Assumption 3), the
leakage :math:`\sigma`, the bound :math:`\Sigma` on the approximation error
(Assumption 4) and the bound :math:`W` on the ideal weights (Assumption 5):

.. math::

    |e_v| \le \frac{\sigma W^2/4 + \Sigma}{Q}                     \quad (38)

    \lVert\bar w\rVert \le \tfrac12 W + \sqrt{\tfrac14 W^2 + \Sigma/\sigma} \quad (40)

    |e| \le \frac{\sigma W^2/4 + \Sigma}{Q\lambda}                 \quad (41)

In the paper's meaning, :math:`w^*` are the ideal weights of the network for
the true coupling, :math:`\Sigma` bounds how far even they are from it and
:math:`W` bounds their norm. From a run:

- :math:`w^*`: the best weights of the network's activations for the true
  coupling :math:`r` over the window (least squares, smallest-norm solution:
  singular values below 1e-6 of the largest are dropped, since the
  activations along one orbit are nearly collinear and the plain fit is
  dominated by huge cancelling weights);
- :math:`\Sigma = \max |r - \phi^T w^*|` over the window;
- :math:`W = \lVert w^*\rVert`.

None of these depends on what the network did, so a run can land outside:
a network that never reaches its ideal weights, or a coupling its inputs
cannot represent (large :math:`\Sigma`), is reported as such.

(38) and (40) say where :math:`\dot V < 0`; strictly, the error is
ultimately bounded by the level set of :math:`V` that contains the box they
define, :math:`|e_v| \le \sqrt{b_{38}^2 + b_{40}^2/\Gamma}`, reported too.
Without leakage (:math:`\sigma = 0`) eq. (40) does not apply: its bound and
the level set are reported as None, and so is whether the run is inside it.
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
        Sigma: approximation error of the ideal weights, max |r - phi^T w*|
            [m/s^2].
        W: norm of the ideal weights, ||w*||.
        bound_38: ultimate bound on |e_v| [m/s].
        bound_40: ultimate bound on the weight error norm; None without
            leakage.
        bound_41: ultimate bound on |e| [m].
        bound_level_set: level-set bound on |e_v| [m/s]; None without
            leakage.
        max_filtered_error: largest |e_v| over the window [m/s].
        max_error: largest |e| over the window [m].
        max_weight_error: largest norm of w* - w over the window.
        inside_38: whether max |e_v| <= bound_38.
        inside_40: whether max weight error <= bound_40; None without
            leakage (the bound does not apply).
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
    bound_40: float | None
    bound_41: float
    bound_level_set: float | None
    max_filtered_error: float
    max_error: float
    max_weight_error: float
    inside_38: bool
    inside_40: bool | None
    inside_41: bool

    def to_dict(self) -> dict:
        """JSON-friendly dict (None stays None)."""
        return {
            k: (str(v) if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in asdict(self).items()
        }


def ideal_weights(activations: np.ndarray, coupling: np.ndarray) -> np.ndarray:
    """Smallest-norm least-squares weights of ``activations`` for ``coupling``.

    Args:
        activations: (T, n_units) activations along the run.
        coupling: (T, m) true coupling [m/s^2].

    Returns:
        w*, (n_units, m).
    """
    w_star, *_ = np.linalg.lstsq(activations, coupling, rcond=IDEAL_WEIGHTS_RCOND)
    return w_star


def lyapunov_check(
    log: SimulationLog,
    coupling: np.ndarray,
    kp,
    kd,
    lam,
    sigma: float,
    gain,
    window: tuple[float, float],
    activations: np.ndarray,
) -> list[LyapunovCheck]:
    """Evaluate eqs. (38), (40), (41) for a run of the paper's network.

    Args:
        log: the run (with logged weights).
        coupling: true coupling residual per step, (steps, m) [m/s^2].
        kp: task stiffness per axis (or scalar) [1/s^2].
        kd: task damping per axis [1/s].
        lam: lambda per axis [1/s].
        sigma: leakage of the adaptation law [s/m].
        gain: adaptation gain per axis (or scalar).
        window: ``(start, stop)`` of the evaluation window [s].
        activations: network activations per step, (steps, n_units).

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
    w_mask = (log.weights_t >= window[0] - 1e-9) & (log.weights_t < window[1] - 1e-9)
    phi = activations[mask]
    w_star = ideal_weights(phi, coupling[mask])  # (n_units, m)
    approximation = coupling[mask] - phi @ w_star
    checks = []
    for k, axis in enumerate(log.task_axes):
        q_rate = assumption3_rate(float(kp[k]), float(kd[k]), float(lam[k]))
        filtered = e_dot[:, k] + lam[k] * e[:, k]
        big_sigma = float(np.max(np.abs(approximation[:, k])))
        big_w = float(np.linalg.norm(w_star[:, k]))
        b38 = (sigma * big_w**2 / 4.0 + big_sigma) / q_rate
        b41 = b38 / lam[k]
        if sigma > 0:
            b40 = 0.5 * big_w + math.sqrt(0.25 * big_w**2 + big_sigma / sigma)
            level = math.sqrt(b38**2 + b40**2 / gain[k])
        else:
            b40 = level = None
        w_err = float(
            np.max(
                np.linalg.norm(
                    w_star[:, k][None, :] - log.weights[w_mask, :, k], axis=1
                )
            )
        )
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
                inside_40=None if b40 is None else bool(w_err <= b40),
                inside_41=bool(max_e <= b41),
            )
        )
    return checks
