"""Archard pin wear: relative rotation at each pin, and the wear volume in the mean-force and exact forms.

V = k F s with s = Δφ r_pin the sliding distance (the paper's Eq. 5), and the bearing's pressure-velocity (PV)
product. Batched over designs; the crank-angle axis is axis 1.

Fast twins: the generated kernel (:mod:`linkwear.fast_codegen`) computes the same sums angle by angle.
"""

import numpy as np

WEAR_FORMS = ("mean", "exact")


def wrap(angle: np.ndarray) -> np.ndarray:
    """Wrap angles to [-π, π) [rad]."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def rotation_steps(relative_angle: np.ndarray) -> np.ndarray:
    """Per-sample relative rotation wrap(φ_{i+1} - φ_i), periodic, same shape as the input [rad].

    Parameters
    ----------
    relative_angle : ndarray, shape (n_design, n_theta, n_pin) [rad], φ_A - φ_B of each pin's two bodies
    """
    return wrap(np.roll(relative_angle, -1, axis=1) - relative_angle)


def relative_rotation(steps: np.ndarray) -> np.ndarray:
    """Δφ = Σ_i |wrap(Δ(φ_A - φ_B))| over one cycle, shape (n_design, n_pin) [rad]."""
    return np.abs(steps).sum(axis=1)


def net_turns(steps: np.ndarray) -> np.ndarray:
    """Net number of full relative revolutions per cycle, shape (n_design, n_pin) [-] (integers)."""
    return np.rint(steps.sum(axis=1) / (2.0 * np.pi))


def wear_mean_force(mean_force, rotation, k, pin_radius):
    """Mean-force form V = k F̄ Δφ r_pin, the paper's table, shape (n_design, n_pin) [m^3].

    Parameters
    ----------
    mean_force : ndarray, shape (n_design, n_pin) [N], the cycle mean of |F|
    rotation : ndarray, shape (n_design, n_pin) [rad]
    k : float [m^3/(N m)], dimensional Archard coefficient
    pin_radius : float [m]
    """
    return k * mean_force * rotation * pin_radius


def wear_exact(force_mag, steps, k, pin_radius):
    """Exact form V = k r_pin Σ_i ½(|F_i| + |F_{i+1}|) |Δφ_i|, periodic, shape (n_design, n_pin) [m^3].

    Parameters
    ----------
    force_mag : ndarray, shape (n_design, n_theta, n_pin) [N]
    steps : ndarray, shape (n_design, n_theta, n_pin) [rad], from :func:`rotation_steps`
    """
    average = 0.5 * (force_mag + np.roll(force_mag, -1, axis=1))
    return k * pin_radius * np.sum(average * np.abs(steps), axis=1)


def pressure_velocity(force_mag, relative_rate, pin_radius, pin_length):
    """The bearing's p·v at every angle: p = |F| / (2 r_pin L_pin) on the projected area, v = r_pin |Δφ̇| [Pa m/s].

    So p·v = |F| |Δφ̇| / (2 L_pin): the figure a bushing's PV limit is quoted for (in MPa m/s by makers).
    Fast twin: the ``pressure_velocity`` entry of :data:`linkwear.fast_codegen.ACCUMULATORS` (``pv_peak``,
    ``pv_mean``).

    Parameters
    ----------
    force_mag : ndarray, shape (n_design, n_theta, n_pin) [N]
    relative_rate : ndarray, shape (n_design, n_theta, n_pin) [rad/s], φ̇_A - φ̇_B of each pin's two bodies
    pin_radius, pin_length : float [m], the journal's radius and the bearing's length
    """
    pressure = force_mag / (2.0 * pin_radius * pin_length)
    return pressure * (pin_radius * np.abs(relative_rate))
