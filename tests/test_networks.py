"""The adaptive RBF decoupler (:mod:`mmnn.networks`): eqs. (18)-(19), (29)-(30).

Known values (phi(centre) = 1, zero weights give zero output, zero error
freezes the weights), the adaptation law against the analytic solution of
its zero-order-hold ODE, the stability of its two discretisations, and the
order of update and use.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mmnn.errors import InvalidParameter, MmnnError
from mmnn.interfaces import TaskErrors
from mmnn.networks import (
    AdaptiveDecoupler,
    InputSpace,
    NetworkInputs,
    RBFNetwork,
    SigmaModificationLaw,
    grid_centers,
    grid_width,
    halton_centers,
    nearest_neighbour_width,
    trajectory_centers,
)
from mmnn.networks.settings import RBFSettings, build_rbf_decoupler
from mmnn.signals import Measurement
from mmnn.stacking import stack_pieces

MACRO = ["macro_joint"]
MINI = ["mini_joint_1", "mini_joint_2"]
SPACE = InputSpace(MACRO, MINI, 2)
DT = 1e-3  # [s]


def task_errors(x_r, filtered_error) -> TaskErrors:
    """What the mini's law hands a decoupler; only x_r and e_v matter here.

    One environment: every array is (1, m).
    """
    x_r = np.atleast_2d(np.asarray(x_r, float))
    e_v = np.atleast_2d(np.asarray(filtered_error, float))
    zero = np.zeros_like(x_r)
    return TaskErrors(0.0, x_r, zero, zero, zero, zero, e_v, zero)


def seeded(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


# -- the RBF layer (eqs. 18-19) ------------------------------------------------------


def test_activation_at_a_centre_is_one():
    """phi_j(c_j) = exp(0) = 1 exactly, for every unit and any width."""
    rng = seeded(31)
    centers = halton_centers(12, 3)
    network = RBFNetwork(centers, rng.uniform(0.1, 2.0, size=12), n_outputs=2)
    for j, center in enumerate(centers):
        assert network.compute_activations(center.copy())[j] == 1.0


def test_activation_is_the_gaussian_of_the_distance_and_decreases():
    """Along a ray from a centre, phi = exp(-s^2 / 2 w^2), strictly decreasing.

    The closed form to 1e-14 relative (one exp of a short sum).
    """
    rng = seeded(32)
    center = rng.uniform(-1.0, 1.0, size=4)
    direction = rng.normal(size=4)
    direction /= np.linalg.norm(direction)
    width = 0.4
    network = RBFNetwork(center[None, :], width, n_outputs=1)
    distances = np.linspace(0.0, 2.0, 41)
    phi = np.array(
        [network.compute_activations(center + s * direction)[0] for s in distances]
    )
    np.testing.assert_allclose(
        phi, np.exp(-(distances**2) / (2 * width**2)), rtol=1e-14
    )
    assert np.all(np.diff(phi) < 0.0)
    assert np.all((phi > 0.0) & (phi <= 1.0))


def test_zero_weights_give_zero_output():
    """A fresh (or reset) network outputs exactly zero for any input."""
    rng = seeded(33)
    network = RBFNetwork(grid_centers([3, 3]), 1.0, n_outputs=2, bias=True)
    for z in rng.uniform(-2.0, 2.0, size=(20, 2)):
        np.testing.assert_array_equal(
            network.compute_output(network.compute_activations(z)), [0.0, 0.0]
        )
    network.weights[:] = 1.0
    network.reset()
    np.testing.assert_array_equal(network.weights, 0.0)


def test_output_is_w_transpose_phi_per_axis():
    """NN_k = sum_j w_jk phi_j (eqs. 18-19), against an explicit loop."""
    rng = seeded(34)
    network = RBFNetwork(halton_centers(7, 2), 0.5, n_outputs=2)
    network.weights[:] = rng.normal(size=network.weights.shape)
    z = rng.uniform(-1.0, 1.0, size=2)
    phi = network.compute_activations(z)
    for k in range(2):
        expected = math.fsum(network.weights[0, j, k] * phi[j] for j in range(7))
        assert network.compute_output(phi)[k] == pytest.approx(expected, rel=1e-14)


def test_bias_unit_has_activation_one():
    """With bias = True the last activation is the constant 1.

    The weights have the environment axis first: (N = 1, n_units, m).
    """
    network = RBFNetwork(grid_centers([2, 2]), 1.0, n_outputs=2, bias=True)
    assert network.n_units == 5 and network.weights.shape == (1, 5, 2)
    assert network.compute_activations(np.array([5.0, -5.0]))[-1] == 1.0


# -- the adaptation law (eqs. 29-30) ------------------------------------------------


@pytest.mark.parametrize("integration", ["exact", "euler"])
def test_zero_filtered_error_freezes_the_weights(integration):
    """e_v = 0: both terms of eq. (29) vanish, the weights do not change at all."""
    rng = seeded(35)
    weights = rng.normal(size=(6, 2))
    before = weights.copy()
    law = SigmaModificationLaw(1e4, 0.5, DT, 2, integration)
    law.update(weights, rng.uniform(0.0, 1.0, size=6), np.zeros(2))
    np.testing.assert_array_equal(weights, before)


def test_weight_change_is_gamma_phi_e_v_dt_without_leakage():
    """Without leakage one step adds dt Gamma phi e_v: a tiny Gamma barely moves w.

    The increment is linear in Gamma (1e-12 relative): Gamma = 1e-9 moves
    the weights by 1e-9 dt phi e_v, Gamma = 1e4 by 1e4 dt phi e_v.
    """
    rng = seeded(36)
    phi = rng.uniform(0.0, 1.0, size=5)
    e_v = np.array([0.3, -0.7])
    for gain in (1e-9, 1.0, 1e4):
        for integration in ("exact", "euler"):
            weights = np.zeros((5, 2))
            SigmaModificationLaw(gain, 0.0, DT, 2, integration).update(
                weights, phi, e_v
            )
            np.testing.assert_allclose(
                weights, DT * gain * np.outer(phi, e_v), rtol=1e-12, atol=0
            )


def test_zero_adaptation_gain_is_rejected():
    """Gamma must be > 0 (eqs. 29-30 state Gamma > 0): Gamma = 0 raises."""
    with pytest.raises(InvalidParameter, match="adaptation_gain"):
        SigmaModificationLaw(0.0, 0.1, DT, 2)


def test_exact_integration_is_the_analytic_solution_of_the_held_ode():
    """'exact' = solution of w' = a - b w over dt with a, b held (ZOH).

    a = Gamma phi e_v, b = sigma Gamma |e_v|. Compared with the closed form
    w(dt) = a/b + (w0 - a/b) exp(-b dt) to 1e-12 relative, and with scipy's
    RK45 at rtol 1e-12 (agreement 1e-9), for b dt from 1e-3 to 50.
    """
    rng = seeded(37)
    phi = rng.uniform(0.0, 1.0, size=4)
    for b_dt in (1e-3, 0.5, 3.0, 50.0):
        gain = np.array([2e3, 5e3])
        e_v = np.array([0.4, -0.9])
        sigma = b_dt / (DT * gain[0] * abs(e_v[0]))  # axis 0 has b dt = b_dt
        w0 = rng.normal(size=(4, 2))
        weights = w0.copy()
        SigmaModificationLaw(gain, sigma, DT, 2, "exact").update(weights, phi, e_v)
        for k in range(2):
            a = gain[k] * phi * e_v[k]
            b = sigma * gain[k] * abs(e_v[k])
            closed = a / b + (w0[:, k] - a / b) * math.exp(-b * DT)
            np.testing.assert_allclose(weights[:, k], closed, rtol=1e-12, atol=1e-14)
            ode = solve_ivp(
                lambda t, w, a=a, b=b: a - b * w,
                (0.0, DT),
                w0[:, k],
                method="RK45",
                rtol=1e-12,
                atol=1e-14,
            )
            np.testing.assert_allclose(
                weights[:, k], ode.y[:, -1], rtol=1e-9, atol=1e-12
            )


def test_euler_leakage_diverges_past_b_dt_2_while_exact_decays():
    """With zero drive (phi = 0) and b dt = 2.5, Euler grows as 1.5^n.

    Euler's factor is 1 - b dt = -1.5: |w_n| = 1.5^n |w_0| (1e-12 relative);
    the exact law decays as exp(-2.5 n). Below the limit (b dt = 0.5) Euler
    decays too, as 0.5^n.
    """
    gain, e_v, n = 1e3, np.array([0.5, 0.5]), 40
    w0 = seeded(38).normal(size=(3, 2))
    for b_dt, euler_factor in ((2.5, 1.5), (0.5, 0.5)):
        sigma = b_dt / (DT * gain * 0.5)
        euler, exact = w0.copy(), w0.copy()
        euler_law = SigmaModificationLaw(gain, sigma, DT, 2, "euler")
        exact_law = SigmaModificationLaw(gain, sigma, DT, 2, "exact")
        for _ in range(n):
            euler_law.update(euler, np.zeros(3), e_v)
            exact_law.update(exact, np.zeros(3), e_v)
        np.testing.assert_allclose(
            np.linalg.norm(euler), euler_factor**n * np.linalg.norm(w0), rtol=1e-12
        )
        np.testing.assert_allclose(
            np.linalg.norm(exact), math.exp(-b_dt * n) * np.linalg.norm(w0), rtol=1e-12
        )
    assert 1.5**n > 1e7  # the Euler weights did blow up


def test_positive_error_and_activation_increase_the_weights():
    """e_v > 0, phi > 0: w' = +Gamma phi e_v > 0, the stabilising sign (eq. 34).

    With e = x_r - x, a positive NN raises the commanded acceleration and so
    reduces e_v; the weights must grow when e_v > 0 and shrink when < 0.
    """
    phi = np.array([0.2, 0.9, 0.5])
    law = SigmaModificationLaw(1e4, 0.0, DT, 2)
    weights = np.zeros((3, 2))
    law.update(weights, phi, np.array([0.1, -0.1]))
    assert np.all(weights[:, 0] > 0.0)
    assert np.all(weights[:, 1] < 0.0)


def _decoupler(order: str) -> AdaptiveDecoupler:
    names = ["q[macro_joint]", "v[macro_joint]"]
    inputs = NetworkInputs(
        names,
        SPACE.names,
        {"q[macro_joint]": (-0.05, 0.05), "v[macro_joint]": (-0.3, 0.3)},
    )
    network = RBFNetwork(grid_centers([3, 3]), grid_width([3, 3]), 2)
    law = SigmaModificationLaw(1e4, 0.1, DT, 2)
    return AdaptiveDecoupler(network, law, inputs, order)


def _measurement(q, v) -> Measurement:
    q, v = np.asarray(q, float), np.asarray(v, float)
    return Measurement.from_arrays(0.0, q, v, np.array([1.2, 0.1]), np.zeros(2), 1)


@pytest.mark.parametrize("order", ["update_then_use", "use_then_update"])
def test_update_and_use_order(order):
    """update_then_use returns w_new^T phi; use_then_update returns w_old^T phi.

    Two steps from zero weights at different inputs; the returned NN is
    compared with the weights held before and after each call. One
    environment: NN (1, m), phi (1, n_units), weights (1, n_units, m).
    """
    decoupler = _decoupler(order)
    e_v = np.array([0.02, -0.01])
    for q1, v1 in ((0.01, 0.1), (-0.02, 0.05)):
        meas = _measurement([q1, 0.6, -1.2], [v1, 0.0, 0.0])
        w_old = decoupler.weights.copy()
        nn = decoupler.compute_correction(meas, task_errors(np.zeros(2), e_v)).copy()
        w_new = decoupler.weights.copy()
        phi = decoupler.activations
        assert nn.shape == (1, 2) and phi.shape == (1, 9)
        assert not np.array_equal(w_old, w_new)
        used = w_new if order == "update_then_use" else w_old
        np.testing.assert_allclose(nn[0], phi[0] @ used[0], rtol=1e-14, atol=1e-300)
    decoupler.reset()
    np.testing.assert_array_equal(decoupler.weights, 0.0)


def test_stacked_adaptive_decouplers_equal_each_single_one_bit_for_bit():
    """N = 3 paper decouplers stacked step each environment exactly as it alone.

    The environments differ in Gamma (per axis), sigma, the units' widths
    and the inputs' ranges (the law's gain (N, m) and sigma (N,), the
    layer's widths (N, n)); each gets its own readings and e_v. Over 200
    steps every NN, activation and weight of the stack equals the single
    decoupler's.
    """
    envs = [
        (1e4, 0.1, 0.5, 0.05, 0.3),
        ([2e4, 5e3], 0.0, 0.9, 0.1, 0.6),
        (3e3, 2.0, 0.7, 0.02, 0.2),
    ]

    def build(gain, sigma, width, q_half, v_half):
        names = ["q[macro_joint]", "v[macro_joint]"]
        ranges = {names[0]: (-q_half, q_half), names[1]: (-v_half, v_half)}
        inputs = NetworkInputs(names, SPACE.names, ranges)
        network = RBFNetwork(grid_centers([3, 3]), width, 2)
        return AdaptiveDecoupler(
            network, SigmaModificationLaw(gain, sigma, DT, 2), inputs
        )

    singles = [build(*env) for env in envs]
    stacked = stack_pieces([build(*env) for env in envs])
    assert isinstance(stacked, AdaptiveDecoupler) and stacked.n_env == 3
    assert stacked.law.gain.shape == (3, 2) and stacked.law.sigma.shape == (3,)
    rng = seeded(40)
    together = Measurement(1, 2, 2, n_env=3)
    for k in range(200):
        q = np.column_stack(
            (0.03 * np.sin(0.02 * k + np.arange(3)), np.tile([0.6, -1.2], (3, 1)))
        )
        v = np.column_stack((0.2 * np.cos(0.02 * k + np.arange(3)), np.zeros((3, 2))))
        e_v = 0.01 * rng.normal(size=(3, 2))
        together.q[:], together.v[:] = q, v
        out = stacked.compute_correction(together, task_errors(np.zeros((3, 2)), e_v))
        for e, single in enumerate(singles):
            alone = single.compute_correction(
                _measurement(q[e], v[e]), task_errors(np.zeros(2), e_v[e])
            )
            np.testing.assert_array_equal(out[e], alone[0], err_msg=f"env {e}")
            np.testing.assert_array_equal(stacked.activations[e], single.activations[0])
    for e, single in enumerate(singles):
        np.testing.assert_array_equal(stacked.weights[e], single.weights[0])
    assert not np.array_equal(stacked.weights[0], stacked.weights[1])


def test_invalid_order_is_rejected():
    """An unknown order raises InvalidParameter listing the valid ones."""
    base = _decoupler("update_then_use")
    with pytest.raises(InvalidParameter, match="update_then_use, use_then_update"):
        AdaptiveDecoupler(base.network, base.law, base.inputs, order="simultaneous")


# -- centres ------------------------------------------------------------------------


def test_grid_centers_shape_and_extremes():
    """A (4, 3, 1) grid has 12 points; axes span [-1, 1], a 1-point axis sits at 0."""
    centers = grid_centers([4, 3, 1])
    assert centers.shape == (12, 3)
    np.testing.assert_array_equal(centers.min(axis=0), [-1.0, -1.0, 0.0])
    np.testing.assert_array_equal(centers.max(axis=0), [1.0, 1.0, 0.0])
    assert len({tuple(c) for c in centers}) == 12
    np.testing.assert_allclose(np.unique(centers[:, 0]), [-1, -1 / 3, 1 / 3, 1])
    assert grid_width([4, 3, 1]) == pytest.approx(2.0 / 3.0)  # the finest spacing


def test_grid_nearest_neighbour_width_is_the_spacing():
    """On a 5x5 grid every centre's nearest neighbour is one spacing (0.5) away."""
    assert nearest_neighbour_width(grid_centers([5, 5])) == pytest.approx(
        0.5, rel=1e-14
    )


def test_halton_centers_are_the_radical_inverses_in_the_box():
    """Halton points lie in [-1, 1] and are 2 g_b(i) - 1 for the radical inverse g_b.

    g_2(1..4) = 1/2, 1/4, 3/4, 1/8 and g_3(1..4) = 1/3, 2/3, 1/9, 4/9 by
    the definition (digits of i in base b mirrored about the point).
    """
    points = halton_centers(200, 5)
    assert points.shape == (200, 5)
    assert np.all((points >= -1.0) & (points <= 1.0))
    np.testing.assert_allclose(
        points[:4, 0], 2 * np.array([1 / 2, 1 / 4, 3 / 4, 1 / 8]) - 1
    )
    np.testing.assert_allclose(
        points[:4, 1], 2 * np.array([1 / 3, 2 / 3, 1 / 9, 4 / 9]) - 1
    )
    assert len({tuple(p) for p in points}) == 200


def test_trajectory_centers_are_deterministic_and_find_the_clusters():
    """k-means centres: same seed, same centres; three blobs give their means.

    Blobs of 200 points, std 0.02, at three corners; each found centre is
    within 0.01 of a blob's sample mean (the means differ by ~1.4, so k-means
    cannot mix them; 0.01 ~ 7 standard errors of a blob mean).
    """
    rng = seeded(39)
    means = np.array([[-0.5, -0.5], [0.5, -0.5], [0.0, 0.5]])
    samples = np.concatenate([m + 0.02 * rng.normal(size=(200, 2)) for m in means])
    first = trajectory_centers(samples, 3, seed=5)
    np.testing.assert_array_equal(first, trajectory_centers(samples, 3, seed=5))
    blob_means = samples.reshape(3, 200, 2).mean(axis=1)
    for center in first:
        assert np.min(np.linalg.norm(blob_means - center, axis=1)) < 0.01


# -- inputs ---------------------------------------------------------------------------


def test_normalisation_maps_the_declared_range_to_unit_box():
    """Each input's [low, high] maps to [-1, 1] and its midpoint to 0.

    Raw values are (N = 1, d), as :meth:`NetworkInputs.raw` gives them.
    """
    names = ["q[macro_joint]", "v[mini_joint_2]", "y_r"]
    ranges = {names[0]: (-0.05, 0.05), names[1]: (-2.0, 6.0), names[2]: (0.5, 1.5)}
    inputs = NetworkInputs(names, SPACE.names, ranges)
    lows = np.array([[r[0] for r in ranges.values()]])
    highs = np.array([[r[1] for r in ranges.values()]])
    for raw, expected in ((lows, -1.0), (highs, 1.0), ((lows + highs) / 2, 0.0)):
        z = inputs.normalize(raw)
        assert z.shape == (1, 3)
        np.testing.assert_allclose(z, expected, rtol=0, atol=1e-15)


def test_inputs_pick_the_named_signals_from_a_measurement():
    """raw() returns exactly the selected readings, in the selected order."""
    names = ["y_r", "v[macro_joint]", "q[mini_joint_2]", "x"]
    inputs = NetworkInputs(names, SPACE.names, {n: (-1.0, 1.0) for n in names})
    q, v = np.array([0.1, 0.2, 0.3]), np.array([-1.0, -2.0, -3.0])
    meas = Measurement.from_arrays(0.0, q, v, np.array([1.1, 1.2]), np.zeros(2), 1)
    np.testing.assert_array_equal(
        inputs.raw(meas, np.array([[2.1, 2.2]])), [[2.2, -1.0, 0.3, 1.1]]
    )


def test_acceleration_inputs_are_backward_differences_of_the_velocity_readings():
    """a[j] is 0 at the first step, then (v_k - v_{k-1}) / dt; reset forgets."""
    names = ["a[mini_joint_1]", "x_r", "a[macro_joint]"]
    inputs = NetworkInputs(names, SPACE.names, {n: (-1.0, 1.0) for n in names}, DT)
    x_r = np.array([2.1, 2.2])
    readings = [np.array([0.5, -1.0, 2.0]), np.array([0.6, -1.5, 2.0])]
    raw = [  # raw() returns a buffer of the inputs': copy each tick's row
        inputs.raw(
            Measurement.from_arrays(0.0, np.zeros(3), v, x_r, x_r, 1), x_r[None]
        )[0].copy()
        for v in readings
    ]
    np.testing.assert_array_equal(raw[0], [0.0, 2.1, 0.0])
    diff = (readings[1] - readings[0]) / DT
    np.testing.assert_allclose(raw[1], [diff[1], 2.1, diff[0]], rtol=1e-15)
    inputs.reset()
    meas = Measurement.from_arrays(0.0, np.zeros(3), readings[1], x_r, x_r, 1)
    np.testing.assert_array_equal(inputs.raw(meas, x_r[None]), [[0.0, 2.1, 0.0]])


def test_paper_inputs_are_the_ten_signals_of_section_iv():
    """theta1..3, their rates, x, y, x_r, y_r."""
    assert SPACE.paper_inputs() == (
        "q[macro_joint]",
        "q[mini_joint_1]",
        "q[mini_joint_2]",
        "v[macro_joint]",
        "v[mini_joint_1]",
        "v[mini_joint_2]",
        "x",
        "y",
        "x_r",
        "y_r",
    )


def test_unknown_input_name_raises_invalid_parameter():
    """A name that is not an available signal is rejected, listing the valid ones."""
    with pytest.raises(InvalidParameter) as info:
        NetworkInputs(["q[elbow]"], SPACE.names, {})
    assert info.value.value == "q[elbow]"
    assert "q[macro_joint]" in str(info.value)


def test_missing_range_raises_invalid_parameter():
    """A selected input without a declared range is rejected by name."""
    with pytest.raises(InvalidParameter, match="no range declared") as info:
        NetworkInputs(["x"], SPACE.names, {"y": (0.0, 1.0)})
    assert info.value.value == "x"


def test_empty_or_inverted_range_raises_invalid_parameter():
    """A range with low >= high cannot be normalised."""
    with pytest.raises(InvalidParameter, match="low < high"):
        NetworkInputs(["x"], SPACE.names, {"x": (1.0, 1.0)})


def test_settings_factory_expands_groups_into_a_grid_network():
    """Groups q[macro], v[macro] expand; the default grid: 3 x 3 = 9 units, width 1."""
    ranges = SPACE.ranges({"q[macro]": (-0.1, 0.1), "v[macro]": (-1.0, 1.0)})
    inputs = SPACE.select(["q[macro]", "v[macro]"], ranges, DT)
    decoupler = build_rbf_decoupler(RBFSettings(), inputs, 2, DT)
    assert decoupler.inputs.names == ("q[macro_joint]", "v[macro_joint]")
    assert decoupler.network.n_units == 9
    assert decoupler.network.widths.shape == (1, 9)
    np.testing.assert_array_equal(decoupler.network.widths, 1.0)
    np.testing.assert_array_equal(decoupler.law.gain, [[1e4, 1e4]])


def test_range_with_three_bounds_raises_invalid_parameter():
    """A range must be (low, high); anything else is rejected by name."""
    with pytest.raises(InvalidParameter, match="range of x"):
        NetworkInputs(["x"], SPACE.names, {"x": (0.0, 1.0, 2.0)})


def test_widths_of_the_wrong_length_raise_an_mmnn_error():
    """Three widths for two centres is a shape error reported by mmnn."""
    with pytest.raises(MmnnError, match="widths"):
        RBFNetwork(np.zeros((2, 2)), [1.0, 2.0, 3.0], n_outputs=2)


def test_raw_activations_equal_normalised_ones():
    """Folding the normalisation into the layer changes nothing (1e-14).

    The decoupler binds its inputs' normalisation (mid, inverse half-width)
    into the layer and computes phi from the raw readings; the layer's
    activations of the normalised inputs are the same, for raw inputs up to
    1.5 half-widths outside the declared ranges. (e_v = 0: the weights stay
    zero, only phi is compared.)
    """
    names = ["q[macro_joint]", "v[macro_joint]"]
    mid, inv_half = np.array([0.1, -0.2]), np.array([20.0, 3.0])
    ranges = {
        name: (m - 1.0 / s, m + 1.0 / s)
        for name, m, s in zip(names, mid, inv_half, strict=True)
    }
    inputs = NetworkInputs(names, SPACE.names, ranges)
    net = RBFNetwork(grid_centers((3, 3)), 0.8, 2, bias=True)
    law = SigmaModificationLaw(1e4, 0.1, DT, 2)
    decoupler = AdaptiveDecoupler(net, law, inputs)  # binds the inputs
    np.testing.assert_allclose(inputs.mid, [mid], rtol=1e-15)
    np.testing.assert_allclose(inputs.inv_half, [inv_half], rtol=1e-14)
    rng = np.random.default_rng(11)
    for _ in range(20):
        raw = mid + rng.uniform(-1.5, 1.5, 2) / inv_half
        meas = _measurement([raw[0], 0.6, -1.2], [raw[1], 0.0, 0.0])
        decoupler.compute_correction(meas, task_errors(np.zeros(2), np.zeros(2)))
        np.testing.assert_allclose(
            decoupler.activations[0],
            net.compute_activations((raw - mid) * inv_half),
            rtol=1e-13,
            atol=1e-15,
        )
    np.testing.assert_array_equal(decoupler.weights, 0.0)
