"""The wear stage on hand-made inputs: angle wrapping, relative rotation, and both Archard forms in SI units.

Inputs are arrays shaped as :mod:`linkwear.evaluate` passes them, (design, crank angle, pin), so the tests also
hold the axis conventions: two designs and several pins, each with its own known answer.
"""

import math

import numpy as np
import pytest

from linkwear import wear

K = 1e-13  # m^3/(N m), the model's Archard coefficient
R_PIN = 4e-3  # m


def grid(n):
    return 2.0 * np.pi * np.arange(n) / n


def test_wrap_maps_to_the_half_open_interval_minus_pi_to_pi():
    angles = np.array([0.0, np.pi, -np.pi, 1.5 * np.pi, -1.5 * np.pi, 2 * np.pi, 7.0, -7.0, 0.25])
    want = np.array([0.0, -np.pi, -np.pi, -0.5 * np.pi, 0.5 * np.pi, 0.0, 7.0 - 2 * np.pi, 2 * np.pi - 7.0, 0.25])
    got = wear.wrap(angles)
    assert np.allclose(got, want, rtol=0, atol=4e-16)
    assert np.all(got >= -np.pi) and np.all(got < np.pi)


def relative_angles(n):
    """(2 designs, n angles, 4 pins) of relative angles φ_A - φ_B, each known in closed form.

    pin 0: body A turns once counter-clockwise against a body B at rest, given wrapped to [-π, π) as atan2 would
           (so it jumps by -2π once per cycle): Δφ = 2π, net 1
    pin 1: both bodies turn, A twice clockwise and B once counter-clockwise, each angle wrapped: the relative
           angle turns 3 times clockwise: Δφ = 6π, net -3
    pin 2: a rocking pin φ = 0.4 sin θ: Δφ = 4 x 0.4 (on a grid through θ = π/2 and 3π/2), net 0
    pin 3: at rest at π, jittering by ±1e-9 rad across the wrap's edge, given wrapped (so it jumps between
           -π + 1e-9 and π - 1e-9): each change of sign is a step of 2e-9, not of 2π; net 0
    design 1 has the same pins with amplitudes and offsets changed, to hold the design axis apart.
    """
    theta = grid(n)
    out = np.empty((2, n, 4))
    for d, amp in enumerate((0.4, 0.9)):
        out[d, :, 0] = wear.wrap(theta + d)  # body A, one turn, wrapped; body B at rest
        out[d, :, 1] = wear.wrap(-2 * theta) - wear.wrap(theta + 0.3 * d)
        out[d, :, 2] = amp * np.sin(theta)
        out[d, :, 3] = wear.wrap(np.pi + 1e-9 * (-1.0) ** np.arange(n))
    return out


@pytest.mark.parametrize("n", [12, 360, 361])
def test_relative_rotation_and_net_turns_count_the_wrap_around(n):
    steps = wear.rotation_steps(relative_angles(n))
    rotation, turns = wear.relative_rotation(steps), wear.net_turns(steps)
    rocking = [4 * 0.4, 4 * 0.9] if n % 4 == 0 else [None, None]  # the sine's extremes on the grid only if 4 | n
    for d in range(2):
        assert rotation[d, 0] == pytest.approx(2 * np.pi, rel=1e-14)
        assert rotation[d, 1] == pytest.approx(6 * np.pi, rel=1e-14)
        # sign changes of the jitter around the periodic grid: n of them for even n, n - 1 for odd n
        assert rotation[d, 3] == pytest.approx(2e-9 * (n - n % 2), rel=1e-6)  # 2π - 2e-9 keeps 7 digits
        assert turns[d].tolist() == [1.0, -3.0, 0.0, 0.0]
        if rocking[d] is not None:
            assert rotation[d, 2] == pytest.approx(rocking[d], rel=1e-14)
    # every step of pin 0 is +2π/n, the one across the ±π jump too; pin 1 steps by -6π/n
    assert np.allclose(steps[:, :, 0], 2 * np.pi / n, rtol=1e-12, atol=0)
    assert np.allclose(steps[:, :, 1], -6 * np.pi / n, rtol=1e-12, atol=0)


def test_rotation_steps_are_periodic_the_last_step_closes_the_cycle():
    # the last sample's step goes back to the first: φ = (0, 0.1, 0.3, 0.2) -> steps (0.1, 0.2, -0.1, -0.2)
    phi = np.array([0.0, 0.1, 0.3, 0.2])[None, :, None]
    steps = wear.rotation_steps(phi)
    assert np.allclose(steps[0, :, 0], [0.1, 0.2, -0.1, -0.2], rtol=0, atol=1e-15)  # wrap: ulps of π
    assert wear.relative_rotation(steps)[0, 0] == pytest.approx(0.6, rel=1e-14)


def test_mean_force_form_by_hand_in_cubic_metres():
    # V = k F̄ Δφ r_pin: 1e-13 m^3/(N m) x 10 N x 2π rad x 4e-3 m = 8π x 1e-15 m^3
    mean_force = np.array([[10.0, 0.0, 47.63], [2.5, 1.0, 0.0]])
    rotation = np.array([[2 * np.pi, 3.0, 1.6], [4 * np.pi, 0.0, 5.0]])
    volume = wear.wear_mean_force(mean_force, rotation, K, R_PIN)
    assert volume[0, 0] == pytest.approx(8 * np.pi * 1e-15, rel=1e-15)
    assert volume[1, 0] == pytest.approx(4 * np.pi * 1e-15, rel=1e-15)
    assert volume[0, 2] == pytest.approx(1e-13 * 47.63 * 1.6 * 4e-3, rel=1e-15)
    assert volume[0, 1] == 0.0 and volume[1, 1] == 0.0 and volume[1, 2] == 0.0


@pytest.mark.parametrize("n", [36, 361])
def test_exact_form_equals_mean_form_when_the_force_is_constant(n):
    steps = wear.rotation_steps(relative_angles(n))
    force = np.broadcast_to(np.array([3.0, 11.0, 0.5, 20.0]), steps.shape)  # [N], constant over the cycle
    exact = wear.wear_exact(force, steps, K, R_PIN)
    mean = wear.wear_mean_force(force.mean(axis=1), wear.relative_rotation(steps), K, R_PIN)
    assert np.allclose(exact, mean, rtol=1e-14, atol=1e-30)
    # pin 0 turns once: k F r 2π
    assert exact[0, 0] == pytest.approx(K * 3.0 * R_PIN * 2 * np.pi, rel=1e-14)


def test_exact_form_is_the_periodic_trapezoid_sum():
    # written out, one step at a time: V = k r Σ_i ½(|F_i| + |F_(i+1 mod n)|) |Δφ_i|
    rng = np.random.default_rng(7)
    n = 17
    phi = np.cumsum(rng.uniform(-0.5, 0.5, size=(2, n, 3)), axis=1)
    force = rng.uniform(0.0, 40.0, size=(2, n, 3))
    steps = wear.rotation_steps(phi)
    got = wear.wear_exact(force, steps, K, R_PIN)
    for d in range(2):
        for p in range(3):
            total = 0.0
            for i in range(n):
                j = (i + 1) % n
                delta = (phi[d, j, p] - phi[d, i, p] + math.pi) % (2 * math.pi) - math.pi
                total += 0.5 * (force[d, i, p] + force[d, j, p]) * abs(delta)
            assert got[d, p] == pytest.approx(K * R_PIN * total, rel=1e-14)


def test_exact_and_mean_forms_differ_by_the_known_amount_for_a_rocking_pin():
    # φ = A sin θ and |F| = F0 + F1 |cos θ|: the force is largest where the pin turns fastest. In the limit of
    # a fine grid, exact -> k r ∫|F| |dφ| = k r A (4 F0 + π F1), while the mean form gives
    # k r (F0 + 2 F1/π) 4A; both sums converge at second order in the grid step h (measured: 0.11 h² and
    # 0.05 h² relative, 1/4 of that at 2n).
    amp, f0, f1 = 0.7, 5.0, 12.0
    n = 3600
    theta = grid(n)
    phi = (amp * np.sin(theta))[None, :, None]
    force = (f0 + f1 * np.abs(np.cos(theta)))[None, :, None]
    steps = wear.rotation_steps(phi)
    exact = wear.wear_exact(force, steps, K, R_PIN)[0, 0]
    mean = wear.wear_mean_force(force.mean(axis=1), wear.relative_rotation(steps), K, R_PIN)[0, 0]
    h = 2 * np.pi / n
    assert exact == pytest.approx(K * R_PIN * amp * (4 * f0 + np.pi * f1), rel=0.2 * h**2)
    assert mean == pytest.approx(K * R_PIN * (f0 + 2 * f1 / np.pi) * 4 * amp, rel=0.1 * h**2)
    assert exact / mean == pytest.approx((4 * f0 + np.pi * f1) / (4 * f0 + 8 * f1 / np.pi), rel=0.3 * h**2)


def test_pressure_velocity_by_hand():
    # 100 N on a 4 mm journal in an 8 mm bearing turning at 2π rad/s relative: p = 100 / (2 x 4e-3 x 8e-3) Pa,
    # v = 4e-3 x 2π m/s; the sign of the relative rate does not matter
    force = np.full((1, 4, 2), 100.0)
    rate = np.array([2.0 * np.pi, -2.0 * np.pi, 0.0, np.pi])[None, :, None] * np.ones((1, 4, 2))
    pv = wear.pressure_velocity(force, rate, 4e-3, 8e-3)
    p, v = 100.0 / (2 * 4e-3 * 8e-3), 4e-3 * 2.0 * np.pi
    np.testing.assert_allclose(pv[0, :, 0], [p * v, p * v, 0.0, p * v / 2], rtol=1e-15)
    assert pv[0, 0, 0] == pytest.approx(100.0 * 2.0 * np.pi / (2 * 8e-3), rel=1e-15)  # |F| |Δφ̇| / (2 L)
