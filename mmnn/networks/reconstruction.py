r"""The coupling a correction missed, read back from the measured error.

With the mini's own gains the task error obeys
:math:`\ddot e + K_d\dot e + K_p e = r - NN` (eq. 17 closed on the mini's
model), i.e. :math:`r - NN = \frac{s^2 + K_d s + K_p}{s + \lambda}\,e_v`.
Filtering both sides by :math:`F(s) = 1/(\tau s + 1)` makes that a proper
filter of what the sensor reports:

.. math::

    \varepsilon = F[\ddot x_r + K_d\dot x_r + K_p x_r]
        - F\frac{s^2 + K_d s + K_p}{s + \lambda}[\dot x + \lambda x]
        \approx F[r - NN](t - L),

the measured end-point's part through the filter and the reference's part
from its own derivatives (as the law uses them), taken L steps back to meet
the measurement (L the end-point sensor's latency, read from the samples'
time stamps). For a constant reference it is F applied to :math:`e_v`; a
reference that jumps (a set-point moved at once) is not differentiated, so
the jump is not mistaken for coupling. Positions are taken from the first
reference, so that the filters start at rest.

The default decoupler learns from it with F slow (about 1 Hz: the noise
averages); its supervisor watches it with F fast (30 Hz: a harmful
correction shows within a fraction of a second). One :class:`Reconstruction`
runs both, side by side, on one reading of the task errors.
"""

from __future__ import annotations

import math

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from .._jit import kernel
from .._validation import below_nyquist, positive, positive_vector
from ..estimators._signals import History
from ..filters import StreamingFilter, batch_biquad_step
from ..interfaces import TaskErrors
from ..stacking import Stacked


def low_pass(cutoff: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """F(s) = 1/(tau s + 1) at ``cutoff`` [Hz], bilinear at ``dt``: ``(b, a)``."""
    tau = 1.0 / (2.0 * math.pi * cutoff)
    return scipy.signal.bilinear([1.0], [tau, 1.0], fs=1.0 / dt)


class Reconstruction(Stacked):
    r""":math:`\varepsilon`, the coupling the applied correction missed (see above).

    With several cut-offs, :math:`\varepsilon` through each F, side by
    side (block i of m channels through the i-th): one set of inputs, read
    once, for a slow F that learns and a fast one that supervises.

    Args:
        kp: the mini's task stiffness per axis [1/s^2].
        kd: its damping per axis [1/s].
        lam: its filtered-error bandwidth per axis [1/s].
        dt: control period [s].
        cutoff: F's cut-off [Hz], below Nyquist; or several.
    """

    shared = ("task_dim", "dt")
    env_fields = ("cutoff", "_kp", "_kd", "_lam", "_origin")
    parts = ("_error_filters", "_reference_filter", "_references")

    def __init__(self, kp, kd, lam, dt: float, cutoff):
        m = np.size(kp)
        kp, kd, lam = (
            positive_vector(g, m, name)
            for g, name in ((kp, "kp"), (kd, "kd"), (lam, "lam"))
        )
        self.task_dim = m
        self.dt = positive(dt, "dt")
        cutoffs = [
            below_nyquist(positive(c, "filter_cutoff"), dt, "filter_cutoff")
            for c in np.atleast_1d(np.asarray(cutoff, dtype=float))
        ]
        #: how many filters F, each a block of m channels of the output
        self.blocks = len(cutoffs)
        self.cutoff = np.array([cutoffs])
        # eps's measured part: F (s^2 + kd s + kp) / (s + lam), one biquad per
        # axis and F; the reference's: F
        sections, references = [], []
        for c in cutoffs:
            tau = 1.0 / (2.0 * math.pi * c)
            sections += [
                scipy.signal.bilinear(
                    [1.0, kd[k], kp[k]],
                    np.polymul([tau, 1.0], [1.0, lam[k]]),
                    fs=1.0 / dt,
                )
                for k in range(m)
            ]
            references += [low_pass(c, dt)] * m
        channels = m * self.blocks
        self._error_filters = StreamingFilter(
            [b for b, _ in sections], [a for _, a in sections], channels
        )
        self._reference_filter = StreamingFilter(
            [b for b, _ in references], [a for _, a in references], channels
        )
        self._references = History(channels)
        self._kp, self._kd, self._lam = kp[None], kd[None], lam[None]
        self._origin = None
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        n, c = self.n_env, self.task_dim * self.blocks
        self._measured = np.empty((n, c))
        self._reference = np.empty((n, c))
        self._missed = np.empty((n, c))
        # what reconstruct() reads and writes besides this tick's task errors
        self._arrays = (
            self._kp,
            self._kd,
            self._lam,
            self._measured,
            self._reference,
            *self._reference_filter.step_arrays,
            self._reference_filter.out,
            *self._error_filters.step_arrays,
            self._error_filters.out,
        )

    @property
    def result(self) -> np.ndarray:
        """The buffer :meth:`missed` writes epsilon into, (N, blocks m) [m/s^2]."""
        return self._missed

    def reset(self) -> None:
        """Zero the filters; forget the references and their origin."""
        self._error_filters.reset()
        self._reference_filter.reset()
        self._references.reset()
        self._origin = None

    def missed(self, task: TaskErrors, latency: int) -> np.ndarray:
        r""":math:`\varepsilon` this tick, (N, blocks m) [m/s^2] (its own buffer).

        Args:
            task: the law's task errors this tick.
            latency: the end-point sensor's latency [control steps].
        """
        return reconstruct(*self.arguments(task, latency))

    def arguments(self, task: TaskErrors, latency: int) -> tuple:
        """:func:`reconstruct`'s arguments for this tick, the delay line advanced.

        For a kernel that runs the reconstruction inside its own
        (``reconstruct(*arguments)``): :meth:`missed` without the call; the
        result is in the last array, which it returns.
        """
        if self._origin is None:
            self._origin = np.array(task.x_r)
        # the reference as it was when the measurement was taken (L steps ago)
        references = self._references
        references.ensure(latency + 1)
        slot = references.advance()
        return (
            task.x_r,
            self._origin,
            task.xd_r,
            task.xdd_r,
            task.filtered_error,
            *self._arrays,
            references.ring,
            slot,
            references.slot(min(references.count, latency + 1)),
            self._missed,
        )


@kernel
def reconstruct(
    x_r,
    origin,
    xd_r,
    xdd_r,
    filtered_error,
    kp,
    kd,
    lam,
    measured,
    reference,
    reference_coefficients,
    reference_s1,
    reference_s2,
    reference_out,
    error_coefficients,
    error_s1,
    error_s2,
    error_out,
    ring,
    slot,
    delayed_slot,
    missed,
):  # pragma: no cover - compiled
    r""":meth:`Reconstruction.missed`'s arithmetic, in one call, into ``missed``.

    The filters' inputs (:func:`missed_parts`, into the first m columns,
    copied to each further block); the reference's through F
    into ``ring[:, slot]`` (the references' delay line) and the
    measured part's through :math:`F(s^2 + K_d s + K_p)/(s + \lambda)`,
    each a step of :func:`~mmnn.filters.batch_biquad_step` on the filter's
    arrays; then :math:`\varepsilon` = the reference of ``delayed_slot``
    minus the filtered measured part, (N, blocks m), returned.
    """
    missed_parts(
        x_r, origin, xd_r, xdd_r, filtered_error, kp, kd, lam, measured, reference
    )
    m = x_r.shape[1]
    for e in range(x_r.shape[0]):  # the same inputs for every F
        for j in range(m, measured.shape[1]):
            measured[e, j] = measured[e, j - m]
            reference[e, j] = reference[e, j - m]
    batch_biquad_step(
        reference_coefficients, reference_s1, reference_s2, reference, reference_out
    )
    for e in range(reference_out.shape[0]):
        for k in range(reference_out.shape[1]):
            ring[e, slot, k] = reference_out[e, k]
    batch_biquad_step(error_coefficients, error_s1, error_s2, measured, error_out)
    for e in range(missed.shape[0]):
        for k in range(missed.shape[1]):
            missed[e, k] = ring[e, delayed_slot, k] - error_out[e, k]
    return missed


@kernel
def missed_parts(
    x_r, origin, xd_r, xdd_r, filtered_error, kp, kd, lam, measured, reference
):  # pragma: no cover - compiled
    r"""The two inputs of :math:`\varepsilon`'s filters, per environment and axis.

    With :math:`x = x_r - x_{r,0}` (positions from the first reference):
    the measured end-point's :math:`\dot x + \lambda x`, from the law's own
    :math:`e_v` (``xd_r + lam x - e_v``), and the reference's
    :math:`\ddot x_r + K_d \dot x_r + K_p x`, all (N, m), written into
    ``measured`` and ``reference``.
    """
    for e in range(x_r.shape[0]):
        for k in range(x_r.shape[1]):
            x = x_r[e, k] - origin[e, k]
            measured[e, k] = xd_r[e, k] + lam[e, k] * x - filtered_error[e, k]
            reference[e, k] = xdd_r[e, k] + kd[e, k] * xd_r[e, k] + kp[e, k] * x
