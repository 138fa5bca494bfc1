"""The gait stage on synthetic foot paths whose metrics are known in closed form.

An ellipse traced at constant crank speed: on a 1° grid its stance is a run of whole degrees symmetric about the
lowest point, so every metric is a finite trigonometric sum with a closed form (the Dirichlet kernel
Σ_{k=-n..n} cos kδ = sin((n + ½)δ) / sin(δ/2)). And a D-shaped path with a flat bottom traced at constant speed:
flatness and ripple are exactly 0. Definitions: docs/mechanism-format.md ("Foot and stance"), the model's
gait metrics.
"""

import math

import numpy as np
import pytest

from linkwear import gait

N = 360  # a 1° grid: it holds θ = 90° and 270°, the ellipse's highest and lowest points
THETA = 2 * np.pi * np.arange(N) / N
OMEGA = 2 * np.pi
X0, Y0, AX, AY = 0.004, -0.08, 0.025, 0.012  # m: centre and half-axes of the ellipse


def ellipse():
    """Foot x, y [m] and v_x [m/s] of x = X0 + AX cos θ, y = Y0 + AY sin θ, shape (1, N)."""
    x = X0 + AX * np.cos(THETA)
    y = Y0 + AY * np.sin(THETA)
    vx = -AX * OMEGA * np.sin(THETA)
    return x[None], y[None], vx[None]


def ellipse_metrics(fraction):
    """The gait metrics of :func:`ellipse` for a stance fraction, by hand.

    Stance is y <= y_min + f (y_max - y_min), i.e. sin θ <= 2f - 1: the whole degrees 270° ± n with
    n = floor(acos(1 - 2f)) in degrees (270° + k has sin = -cos k). Over the 2n + 1 stance samples,
    mean(cos k) = D/(2n+1) with D = sin((n + ½)δ) / sin(δ/2), and mean(cos² k) = (2n + 1 + sin((2n + 1)δ) / sin δ)
    / (2 (2n + 1)), δ = 1°. Then y = Y0 - AY cos k and |v_x| = AX ω cos k over stance.
    """
    n = math.floor(math.degrees(math.acos(1 - 2 * fraction)))
    count, d = 2 * n + 1, math.radians(1.0)
    mean_cos = math.sin((n + 0.5) * d) / math.sin(d / 2) / count
    mean_cos2 = (count + math.sin(count * d) / math.sin(d)) / (2 * count)
    spread = math.sqrt(mean_cos2 - mean_cos**2)  # population std of cos k over the stance samples
    step = 2 * AX * math.sin(math.radians(n))  # x from X0 + AX cos(270° - n) to X0 + AX cos(270° + n)
    return {
        "count": count,
        "duty": count / N,
        "step": step,
        "clearance": AY * (1 + mean_cos),  # y_max = Y0 + AY; mean stance y = Y0 - AY mean(cos k)
        "flatness": AY * spread / step,
        "ripple": spread / mean_cos,
    }


@pytest.mark.parametrize("fraction", [0.15, 0.3])
def test_ellipse_metrics_match_the_closed_form(fraction):
    x, y, vx = ellipse()
    want = ellipse_metrics(fraction)
    stance = gait.stance(y, fraction)
    n = (want["count"] - 1) // 2
    assert np.flatnonzero(stance[0]).tolist() == list(range(270 - n, 271 + n))
    step = gait.step_length(x, stance)
    assert gait.duty(stance)[0] == want["duty"]
    assert step[0] == pytest.approx(want["step"], rel=1e-14)
    assert gait.clearance(y, stance)[0] == pytest.approx(want["clearance"], rel=1e-14)
    assert gait.flatness(y, stance, step)[0] == pytest.approx(want["flatness"], rel=1e-13)  # a std: 75x cancellation
    assert gait.ripple(vx, stance)[0] == pytest.approx(want["ripple"], rel=1e-13)


def test_the_default_fraction_is_the_model_s_15_percent():
    _, y, _ = ellipse()
    assert np.array_equal(gait.stance(y), gait.stance(y, 0.15))
    assert ellipse_metrics(0.15)["count"] == 91  # 225°..315°


def d_path(reverse=False):
    """A flat-bottomed D: 143 stance samples on y = 0 at constant speed, then a swing arc from 0.2 H up to H.

    Returns x, y, v_x with shape (1, N), and the known step and clearance.
    """
    stance_n, height, speed = 143, 0.02, 0.3  # samples, m, m/s
    dt = 2 * np.pi / N / OMEGA
    x = np.empty(N)
    y = np.empty(N)
    vx = np.empty(N)
    x[:stance_n] = speed * dt * np.arange(stance_n)
    y[:stance_n] = 0.0
    vx[:stance_n] = speed
    swing = np.arange(1, N - stance_n + 1)  # 217 samples, the middle one (109) at the top: sin(π 109/218) = 1
    y[stance_n:] = height * (0.2 + 0.8 * np.sin(np.pi * swing / (N - stance_n + 1)))
    x[stance_n:] = x[stance_n - 1] * (1 - swing / (N - stance_n + 1))
    vx[stance_n:] = -speed * 2 * np.sin(np.pi * swing / (N - stance_n + 1))
    if reverse:
        x, vx = -x, -vx
    return x[None], y[None], vx[None], speed * dt * (stance_n - 1), height


@pytest.mark.parametrize("reverse", [False, True])
def test_a_flat_bottom_at_constant_speed_has_zero_flatness_and_ripple(reverse):
    x, y, vx, step_want, height = d_path(reverse)
    stance = gait.stance(y, 0.15)
    assert stance[0].sum() == 143 and stance[0, :143].all()
    step = gait.step_length(x, stance)
    assert gait.duty(stance)[0] == 143 / N
    assert step[0] == pytest.approx(step_want, rel=1e-14)
    assert gait.clearance(y, stance)[0] == pytest.approx(height, rel=1e-15)
    assert gait.flatness(y, stance, step)[0] == 0.0
    assert 0.0 <= gait.ripple(vx, stance)[0] < 1e-15  # |v_x| is the same number at every stance sample


def test_ripple_is_of_the_horizontal_speed_whatever_the_direction():
    # the ellipse traced the other way (x mirrored) has the same ripple; a foot shuffling back and forth at
    # one speed has none: std(|v_x|) / mean(|v_x|), not of the signed v_x
    x, y, vx = ellipse()
    stance = gait.stance(y, 0.15)
    assert gait.ripple(-vx, stance)[0] == pytest.approx(ellipse_metrics(0.15)["ripple"], rel=1e-13)
    shuffle = np.where(np.arange(N) % 2 == 0, 0.3, -0.3)[None]
    assert 0.0 <= gait.ripple(shuffle, stance)[0] < 1e-15


def test_stance_includes_the_threshold_itself():
    # y_min = 0, y_max = 1: the threshold is exactly 0.15, and y = 0.15 is stance (<=), the next double above not
    y = np.array([[0.0, 1.0, 0.15, np.nextafter(0.15, 1.0), 0.5, 0.05]])
    assert gait.stance(y, 0.15)[0].tolist() == [True, False, True, False, False, True]


def test_designs_are_rows_each_with_its_own_metrics():
    ex, ey, evx = ellipse()
    dx, dy, dvx, d_step, d_height = d_path()
    x, y, vx = np.concatenate([ex, dx]), np.concatenate([ey, dy]), np.concatenate([evx, dvx])
    stance = gait.stance(y, 0.15)
    want = ellipse_metrics(0.15)
    step = gait.step_length(x, stance)
    assert gait.duty(stance).tolist() == [want["duty"], 143 / N]
    assert np.allclose(step, [want["step"], d_step], rtol=1e-14, atol=0)
    assert np.allclose(gait.clearance(y, stance), [want["clearance"], d_height], rtol=1e-13, atol=0)
    flatness, ripple = gait.flatness(y, stance, step), gait.ripple(vx, stance)
    assert flatness[0] == pytest.approx(want["flatness"], rel=1e-13) and flatness[1] == 0.0
    assert ripple[0] == pytest.approx(want["ripple"], rel=1e-13) and ripple[1] < 1e-15
