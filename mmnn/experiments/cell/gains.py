"""The macro's PD gains and the flange's linearised response (see :mod:`.`)."""

from __future__ import annotations

import math

import numpy as np

from .posture import flange_jacobian
from .request import DT_S, NOISE_ORDER, SAMPLED_DAMPING, significant


def macro_gains(
    model, q0: np.ndarray, bandwidth: float, damping: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""The macro's PD gains for a bandwidth and a damping ratio.

    Per macro joint j: :math:`k_p = M_{jj}\omega^2`, :math:`k_d = 2\zeta
    M_{jj}\omega`, :math:`\omega = 2\pi f`, with :math:`M_{jj}` the composed
    cell's (the macro with the mini) mass matrix diagonal at ``q0``; each
    gain rounded to 6 significant digits (as written).

    One guard, for the loop sampled every :data:`DT_S`: a joint whose
    effective inertia :math:`m_j = 1/(M^{-1})_{jj}` (the full cell's, the
    mini's joints free) is much smaller than :math:`M_{jj}` (a light last
    wrist link coaxial with the mini's yaw) would have its velocity feedback
    overshoot within one step, unstable once :math:`k_d\Delta t/m_j`
    passes 2. Its damping is capped at :math:`k_d \le
    0.5\,m_j/\Delta t` (:data:`SAMPLED_DAMPING`); its stiffness is kept
    (a softer joint lets the mini's reaction torques spin the light link:
    the xArm7's and the SO-101's last joints diverge then).

    Returns:
        ``(kp [N m/rad], kd [N m s/rad], M_jj [kg m^2], m_j [kg m^2])``.
    """
    n = model.n_macro
    mass = model.mass_matrix(q0)
    inertia = np.diag(mass)[:n].copy()
    effective = 1.0 / np.diag(np.linalg.inv(mass))[:n]
    omega = 2.0 * math.pi * bandwidth
    kp = inertia * omega**2
    kd = np.minimum(2.0 * damping * inertia * omega, SAMPLED_DAMPING * effective / DT_S)
    return (
        np.array([significant(k) for k in kp]),
        np.array([significant(k) for k in kd]),
        inertia,
        effective,
    )


def _closed_loop(model, q0, kp, kd, frequency: float) -> np.ndarray:
    """Flange displacement per N m on each macro joint at ``frequency``, (3, n)."""
    n = model.n_macro
    mass = model.mass_matrix(q0)[:n, :n]
    omega = 2.0 * math.pi * frequency
    dynamic = np.diag(kp) + 1j * omega * np.diag(kd) - omega**2 * mass
    return flange_jacobian(model, q0)[:3] @ np.linalg.inv(dynamic)


def _band(cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies [Hz] and weights of the filtered noise's power spectrum."""
    freqs = np.linspace(cutoff / 200.0, 4.0 * cutoff, 200)
    weights = 1.0 / (1.0 + (freqs / cutoff) ** (2 * NOISE_ORDER))
    return freqs, weights / weights.sum()


def flange_response(model, q0, kp, kd, disturbance: str, frequency: float):
    r"""The flange's displacement per N m on each macro joint, (3, n) or (F, 3, n).

    The linearised closed loop :math:`(K_p + i\omega K_d - \omega^2 M)^{-1}`
    (the mini held rigid, its weight's gravity stiffness neglected) mapped
    by the flange's Jacobian; for the noise at each frequency of its band,
    with the band's weights.
    """
    if disturbance == "sine":
        return _closed_loop(model, q0, kp, kd, frequency), None
    freqs, weights = _band(frequency)
    return np.array([_closed_loop(model, q0, kp, kd, f) for f in freqs]), weights


def flange_mobility(model, q0, kp, kd, disturbance: str, frequency: float):
    """Flange displacement amplitude per N m on each macro joint [m/(N m)].

    A sine's amplitude at its frequency; for the noise, the RMS over its
    band (unit RMS torque). See :func:`flange_response`.
    """
    response, weights = flange_response(model, q0, kp, kd, disturbance, frequency)
    if weights is None:
        return np.linalg.norm(response, axis=0)
    power = np.sum(np.abs(response) ** 2, axis=1)  # (F, n)
    return np.sqrt(weights @ power)


def default_joints(model, mobility: np.ndarray) -> tuple[str, ...]:
    """The two macro joints of most flange mobility, in chain order."""
    order = sorted(range(model.n_macro), key=lambda j: (-mobility[j], j))
    return tuple(model.macro_joints[j] for j in sorted(order[:2]))


def sine_phases(count: int) -> list[float]:
    """The sines' phases on ``count`` joints: the k-th shifted by k x 90 deg [rad]."""
    return [k * math.pi / 2.0 for k in range(count)]


def linear_peak_to_peak(
    model, q0, kp, kd, joints, disturbance: str, frequency: float
) -> float:
    """The flange's peak-to-peak motion per N m, from the linearised loop [m/(N m)].

    A sine: twice the largest axis amplitude of the phased sum. Noise: five
    times the largest axis RMS (a first guess; the rule measures).
    """
    index = [model.macro_joints.index(j) for j in joints]
    response, weights = flange_response(model, q0, kp, kd, disturbance, frequency)
    if weights is None:
        phasor = np.exp(1j * np.array(sine_phases(len(index))))
        return float(2.0 * np.abs(response[:, index] @ phasor).max())
    power = np.sum(np.abs(response[:, :, index]) ** 2, axis=2)  # (F, 3)
    return float(5.0 * np.sqrt(weights @ power).max())
