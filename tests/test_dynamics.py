"""The inverse-dynamics stage on cases solved by hand: a crank alone, and a four-bar's free-body diagrams.

Each test calls the stage functions of :mod:`linkwear.dynamics` in the order :mod:`linkwear.evaluate` does,
and compares with a solution written out here: the crank alone in closed form (gravity, centripetal force,
a foot load), and the four-bar by Newton-Euler on each body's free-body diagram, solved one body at a time
(rocker and coupler moments for the coupler-rocker pin, then the forces), not by the 9 x 9 multiplier
system.
"""

import math

import numpy as np
import pytest

from linkwear import dynamics, kinematics
from linkwear.mechanism import parse_mechanism

LINE_DENSITY = 0.05  # kg/m
CRANK_M = 0.02  # m

CRANK_ONLY = """
name = "crank_only"
steps = []
[lengths_mm]
crank = 20.0
[ground]
O = [0.0, 0.0]
[crank]
center = "O"
tip = "A"
length = "crank"
direction = "{direction}"
phase_deg = 25.0
[[bodies]]
name = "crank"
bars = [["O", "A"]]
[[pins]]
point = "O"
bodies = ["crank", "ground"]
[foot]
point = "A"
body = "crank"
[assembly.only]
branches = {{}}
"""

# a Grashof crank-rocker (crank 10, coupler 35, rocker 30, |OB| = 40 mm) with a foot F rigid with the coupler
FOURBAR = """
name = "handbar"
[lengths_mm]
crank = 10.0
coupler = 35.0
rocker = 30.0
[ground]
O = [0.0, 0.0]
B = [-32.0, 24.0]
[crank]
center = "O"
tip = "A"
length = "crank"
[[steps]]
point = "C"
from = ["A", "B"]
radii = ["coupler", "rocker"]
[[steps]]
point = "F"
kind = "attach"
from = ["A", "C"]
along = 20.0
across = -25.0
[[bodies]]
name = "crank"
bars = [["O", "A"]]
[[bodies]]
name = "coupler"
bars = [["A", "C"], ["C", "F"]]
[[bodies]]
name = "rocker"
bars = [["B", "C"]]
[[pins]]
point = "O"
bodies = ["crank", "ground"]
[[pins]]
point = "A"
bodies = ["crank", "coupler"]
[[pins]]
point = "C"
bodies = ["coupler", "rocker"]
[[pins]]
point = "B"
bodies = ["rocker", "ground"]
[foot]
point = "F"
body = "coupler"
[assembly.left]
branches = { C = 1 }
"""

THETA = kinematics.crank_angles(24)


def cross(u, v):
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def run_stages(mech, mode, theta, omega, stance, load, gravity):
    """The dense reference chain of stages, called one by one."""
    kin = kinematics.solve(mech, mech.default_lengths()[None], mode, theta, omega)
    props = dynamics.mass_properties(mech, kin.pos[:, 0], LINE_DENSITY)
    motion = dynamics.body_motion(mech, kin, props)
    foot_pos = kin.pos[:, :, mech.point_index(mech.foot_point)]
    q = dynamics.applied_forces(mech, motion, props, foot_pos, stance, load, gravity)
    reactions = dynamics.solve_dense(mech, kin, motion, props, q)
    return kin, props, motion, q, reactions


def alternating(n):
    return (np.arange(n) % 3 == 0)[None]  # an arbitrary stance pattern: the stage takes any mask


# ------------------------------------------------------------------------------------------------- crank alone
@pytest.mark.parametrize("direction,s", [("ccw", 1), ("cw", -1)])
@pytest.mark.parametrize(
    "omega,gravity,load",
    [(0.0, 9.81, 0.0), (2 * math.pi, 9.81, 0.0), (2 * math.pi, 0.0, 0.0), (3.0, 9.81, 20.0), (0.0, 9.81, 20.0)],
)
def test_a_crank_alone_has_the_closed_form_torque_and_pin_force(direction, s, omega, gravity, load):
    # a uniform bar of mass m = λL turning about O at α = sθ + 25°, constant rate: its centre of mass at
    # (L/2) e(α) has acceleration -ω² (L/2) e(α) and it has no angular acceleration. Drive torque (counter-clockwise)
    # T = m g (L/2) cos α - W L cos α (gravity's moment about O, and the foot load W at the tip in stance;
    # the centripetal force passes through O); the pin force on the crank is m a_cm + (0, m g - W).
    mech = parse_mechanism(CRANK_ONLY.format(direction=direction))
    stance = alternating(THETA.size)
    kin, props, motion, q, reactions = run_stages(mech, "only", THETA, omega, stance, load, gravity)
    m = LINE_DENSITY * CRANK_M
    alpha = s * THETA + math.radians(25.0)
    w = load * stance[0]
    torque_ccw = m * gravity * CRANK_M / 2 * np.cos(alpha) - w * CRANK_M * np.cos(alpha)
    force = np.stack(
        [-m * omega**2 * CRANK_M / 2 * np.cos(alpha), -m * omega**2 * CRANK_M / 2 * np.sin(alpha) + m * gravity - w],
        axis=-1,
    )
    scale = m * (gravity + omega**2 * CRANK_M) + load  # the size of the forces [N]
    assert np.max(np.abs(reactions.crank_torque[0] - s * torque_ccw)) < 1e-14 * scale * CRANK_M
    assert np.max(np.abs(reactions.pin_force[0, :, 0] - force)) < 1e-14 * scale
    if omega > 0:  # the power balance, τ ω = q̇ᵀ M q̈ - Qᵀ q̇, gives the same torque
        energy = dynamics.energy_torque(motion, props, q, omega)
        assert np.max(np.abs(energy[0] - s * torque_ccw)) < 1e-14 * scale * CRANK_M


def test_pure_rotation_pin_force_is_centripetal_and_the_torque_zero():
    omega = 5.0
    mech = parse_mechanism(CRANK_ONLY.format(direction="ccw"))
    kin, props, motion, q, reactions = run_stages(mech, "only", THETA, omega, alternating(THETA.size), 0.0, 0.0)
    m = LINE_DENSITY * CRANK_M
    force = reactions.pin_force[0, :, 0]
    assert np.allclose(np.linalg.norm(force, axis=-1), m * omega**2 * CRANK_M / 2, rtol=1e-14, atol=0)
    centre = motion.cm[0, :, 0]  # the force points from the centre of mass to O
    assert np.allclose(cross(force, centre), 0.0, rtol=0, atol=1e-15 * m * omega**2 * CRANK_M**2)
    assert np.all(np.sum(force * centre, axis=-1) < 0)
    assert np.max(np.abs(reactions.crank_torque)) < 1e-16 * m * omega**2 * CRANK_M**2


def test_crank_alone_jacobian_and_its_condition_number_in_closed_form():
    # Φ_q rows: pin x [1, 0, -r_y], pin y [0, 1, r_x] with r = O - cm = -(L/2) e(α), drive [0, 0, 1].
    # Its singular values are 1 and the roots of λ² - (2 + s²) λ + 1 = 0 (s = L/2, squared values), so
    # cond = λ₊ = 1 + s²/2 + s sqrt(1 + s²/4), the same at every angle.
    mech = parse_mechanism(CRANK_ONLY.format(direction="ccw"))
    kin, props, motion, q, reactions = run_stages(mech, "only", THETA, 1.0, alternating(THETA.size), 0.0, 9.81)
    jac = dynamics.constraint_jacobian(mech, kin, motion)[0]
    r = -CRANK_M / 2 * np.stack([np.cos(THETA + math.radians(25.0)), np.sin(THETA + math.radians(25.0))], -1)
    want = np.zeros((THETA.size, 3, 3))
    want[:, 0, 0] = want[:, 1, 1] = want[:, 2, 2] = 1.0
    want[:, 0, 2], want[:, 1, 2] = -r[:, 1], r[:, 0]
    assert np.max(np.abs(jac - want)) < 1e-17
    half = CRANK_M / 2
    cond = 1 + half**2 / 2 + half * math.sqrt(1 + half**2 / 4)
    assert np.allclose(reactions.cond[0], cond, rtol=1e-13, atol=0)
    assert not reactions.ill.any()


# ---------------------------------------------------------------------------------------------------- four-bar
def simpson_bar(p, q, about):
    """Mass, first moment and second moment about ``about`` of a uniform bar p-q (Simpson: exact for quadratics)."""
    length = np.linalg.norm(q - p)
    mid = 0.5 * (p + q)
    mass = LINE_DENSITY * length
    second = mass / 6 * (np.sum((p - about) ** 2) + 4 * np.sum((mid - about) ** 2) + np.sum((q - about) ** 2))
    return mass, mass * mid, second


BODIES = {"crank": ("OA",), "coupler": ("AC", "CF"), "rocker": ("BC",)}


def hand_body(kin, mech, n, bars):
    """Mass, centre of mass, its acceleration, and inertia about it, of a body of uniform bars, at angle n."""
    pos = {x: kin.pos[0, n, mech.point_index(x)] for x in "OABCF"}
    acc = {x: kin.acc[0, n, mech.point_index(x)] for x in "OABCF"}
    masses = [LINE_DENSITY * np.linalg.norm(pos[q] - pos[p]) for p, q in bars]
    total = sum(masses)
    cm = sum(m * 0.5 * (pos[p] + pos[q]) for m, (p, q) in zip(masses, bars, strict=True)) / total
    a_cm = sum(m * 0.5 * (acc[p] + acc[q]) for m, (p, q) in zip(masses, bars, strict=True)) / total
    inertia = sum(simpson_bar(pos[p], pos[q], cm)[2] for p, q in bars)
    return total, cm, a_cm, inertia


def hand_fourbar(kin, mech, n, stance, load, gravity):
    """Pin forces (O, A, C, B) and drive torque at angle n from each body's free-body diagram.

    Moments of the external forces about a point P equal I α + (cm - P) x m a_cm for a rigid body. The rocker
    about B and the coupler about A give the coupler-rocker pin force f_C (force on the coupler from the
    rocker); Newton's law on each body then gives the others; the crank's moment about O gives the torque.
    """
    o, a, b, c, f = (kin.pos[0, n, mech.point_index(x)] for x in "OABCF")
    acc_a, acc_c = (kin.acc[0, n, mech.point_index(x)] for x in "AC")
    (m_a, cm_a, acc_cm_a, _), (m_b, cm_b, acc_cm_b, i_b), (m_r, cm_r, acc_cm_r, i_r) = (
        hand_body(kin, mech, n, BODIES[k]) for k in ("crank", "coupler", "rocker")
    )
    psi_dd = cross(c - b, acc_c) / np.sum((c - b) ** 2)  # a rigid bar r = |r| e(ψ): r x r̈ = |r|² ψ̈
    mu_dd = cross(c - a, acc_c - acc_a) / np.sum((c - a) ** 2)
    w = np.array([0.0, load * stance])
    g_a, g_b, g_r = (np.array([0.0, -mass * gravity]) for mass in (m_a, m_b, m_r))
    # rocker about B: cross(C - B, -f_C) + cross(cm_r - B, g_r) = I_r ψ̈ + cross(cm_r - B, m_r a_r)
    r1 = i_r * psi_dd + cross(cm_r - b, m_r * acc_cm_r) - cross(cm_r - b, g_r)
    # coupler about A: cross(C - A, f_C) + cross(cm_b - A, g_b) + cross(F - A, W) = I_b μ̈ + cross(cm_b - A, m_b a_b)
    r2 = i_b * mu_dd + cross(cm_b - a, m_b * acc_cm_b) - cross(cm_b - a, g_b) - cross(f - a, w)
    u, v = c - b, c - a  # cross(u, x) = u_x x_1 - u_y x_0
    f_c = np.linalg.solve(np.array([[u[1], -u[0]], [-v[1], v[0]]]), np.array([r1, r2]))
    f_b = m_r * acc_cm_r + f_c - g_r  # rocker: f_B - f_C + g_r = m_r a_r
    f_a = f_c + g_b + w - m_b * acc_cm_b  # coupler: -f_A + f_C + g_b + W = m_b a_b
    f_o = m_a * acc_cm_a - f_a - g_a  # crank: f_O + f_A + g_a = m_a a_a
    # crank about O: cross(A - O, f_A) + cross(cm_a - O, g_a) + T = cross(cm_a - O, m_a a_a) (no angular acceleration)
    torque = cross(cm_a - o, m_a * acc_cm_a) - cross(a - o, f_a) - cross(cm_a - o, g_a)
    return np.array([f_o, f_a, f_c, f_b]), torque


@pytest.mark.parametrize(
    "omega,gravity,load", [(0.0, 9.81, 0.0), (0.0, 9.81, 20.0), (2 * math.pi, 9.81, 20.0), (4 * math.pi, 0.0, 0.0)]
)
def test_fourbar_pin_forces_and_torque_match_the_free_body_diagrams(omega, gravity, load):
    mech = parse_mechanism(FOURBAR)
    stance = alternating(THETA.size)
    kin, props, motion, q, reactions = run_stages(mech, "left", THETA, omega, stance, load, gravity)
    scale = np.max(np.abs(reactions.pin_force))
    assert scale > 1e-3  # the case is not trivially zero
    for n in range(THETA.size):
        forces, torque = hand_fourbar(kin, mech, n, stance[0, n], load, gravity)
        assert np.max(np.abs(reactions.pin_force[0, n] - forces)) < 1e-14 * scale, n  # measured 4e-16
        assert abs(reactions.crank_torque[0, n] - torque) < 1e-14 * scale * 0.01, n  # arms ~ 10 mm; measured 4e-16


def test_static_ground_reactions_carry_the_weight_less_the_foot_load():
    # at rest the two ground pins (O and B; the force on the moving body from the ground) hold up the total
    # weight, less the foot load in stance, and exert no net horizontal force
    mech = parse_mechanism(FOURBAR)
    stance, load = alternating(THETA.size), 20.0
    kin, props, motion, q, reactions = run_stages(mech, "left", THETA, 0.0, stance, load, 9.81)
    weight = 9.81 * LINE_DENSITY * (0.010 + 0.035 + 0.030 + math.hypot(0.015, 0.025))  # crank, A-C, B-C, C-F bars
    ground = reactions.pin_force[0, :, 0] + reactions.pin_force[0, :, 3]
    assert np.allclose(ground[:, 0], 0.0, rtol=0, atol=1e-13 * load)
    assert np.allclose(ground[:, 1], weight - load * stance[0], rtol=0, atol=1e-13 * load)


def test_mass_properties_of_a_bent_two_bar_body_by_integration():
    mech = parse_mechanism(FOURBAR)
    kin = kinematics.solve(mech, mech.default_lengths()[None], "left", THETA[:3], 1.0)
    props = dynamics.mass_properties(mech, kin.pos[:, 1], LINE_DENSITY)
    mass, cm, _, inertia = hand_body(kin, mech, 1, BODIES["coupler"])
    coupler = mech.body_index("coupler")
    assert props.mass[0, coupler] == pytest.approx(mass, rel=1e-15)
    assert props.mass[0, coupler] == pytest.approx(LINE_DENSITY * (0.035 + math.hypot(0.015, 0.025)), rel=1e-14)
    assert props.inertia[0, coupler] == pytest.approx(inertia, rel=1e-13)
    assert np.allclose(props.weights[0, coupler] @ kin.pos[0, 1], cm, rtol=0, atol=1e-17)
    crank = mech.body_index("crank")
    assert props.mass[0, crank] == pytest.approx(LINE_DENSITY * 0.010, rel=1e-15)
    assert props.inertia[0, crank] == pytest.approx(LINE_DENSITY * 0.010**3 / 12, rel=1e-14)


def test_body_motion_angles_and_rates():
    # the crank's angle is the crank angle itself (unwrapped past 2π); the rocker's angular rate is the
    # time derivative of its angle (five-point difference in time)
    omega, h = 2 * math.pi, 1e-3
    mech = parse_mechanism(FOURBAR)
    lengths = mech.default_lengths()[None]

    def phi(theta):
        kin = kinematics.solve(mech, lengths, "left", theta, omega)
        props = dynamics.mass_properties(mech, kin.pos[:, 0], LINE_DENSITY)
        return dynamics.body_motion(mech, kin, props)

    motion = phi(THETA)
    crank, rocker = mech.body_index("crank"), mech.body_index("rocker")
    assert np.allclose(motion.phi[0, :, crank], THETA, rtol=0, atol=1e-14)
    assert np.allclose(motion.phi_vel[0, :, crank], omega, rtol=1e-14, atol=0)
    assert np.max(np.abs(motion.phi_acc[0, :, crank])) < 1e-13 * omega**2

    def stencil(field):
        values = [getattr(phi(THETA + j * h), field)[0, :, rocker] for j in (-2, -1, 1, 2)]
        return (values[0] - 8 * values[1] + 8 * values[2] - values[3]) / (12 * h / omega)

    scale_v = np.max(np.abs(motion.phi_vel[0, :, rocker]))
    assert np.max(np.abs(stencil("phi") - motion.phi_vel[0, :, rocker])) < 1e-11 * scale_v
    scale_a = np.max(np.abs(motion.phi_acc[0, :, rocker]))
    assert np.max(np.abs(stencil("phi_vel") - motion.phi_acc[0, :, rocker])) < 1e-11 * scale_a


def test_applied_forces_are_gravity_and_the_foot_load_with_its_moment():
    mech = parse_mechanism(FOURBAR)
    stance, load, gravity = alternating(THETA.size), 20.0, 9.81
    kin, props, motion, q, _ = run_stages(mech, "left", THETA, 1.0, stance, load, gravity)
    foot = mech.body_index("coupler")
    f = kin.pos[0, :, mech.point_index("F")]
    for b in range(len(mech.bodies)):
        lift = load * stance[0] if b == foot else 0.0
        assert np.array_equal(q[0, :, b, 0], np.zeros(THETA.size))
        assert np.allclose(q[0, :, b, 1], -props.mass[0, b] * gravity + lift, rtol=1e-15, atol=0)
        moment = (f[:, 0] - motion.cm[0, :, b, 0]) * lift  # r x (0, W) = r_x W
        assert np.allclose(q[0, :, b, 2], moment, rtol=1e-15, atol=0)


def test_the_dense_solve_satisfies_the_equations_and_reports_numpys_condition_number():
    mech = parse_mechanism(FOURBAR)
    stance = alternating(THETA.size)
    kin, props, motion, q, reactions = run_stages(mech, "left", THETA, 2 * math.pi, stance, 20.0, 9.81)
    jac = dynamics.constraint_jacobian(mech, kin, motion)[0]  # (n_theta, 9, 9)
    n_pin = len(mech.pins)
    lam = np.concatenate(
        [-reactions.pin_force[0].reshape(THETA.size, 2 * n_pin), -reactions.crank_torque[0][:, None]], axis=1
    )
    mass = np.repeat(props.mass[0], 3).reshape(-1, 3)
    mass[:, 2] = props.inertia[0]
    qdd = np.concatenate([motion.cm_acc[0], motion.phi_acc[0][..., None]], axis=-1)
    rhs = (q[0] - mass[None] * qdd).reshape(THETA.size, -1)
    residual = np.einsum("tji,tj->ti", jac, lam) - rhs
    assert np.max(np.abs(residual)) < 1e-14 * np.max(np.abs(rhs))
    singular = np.linalg.svd(jac, compute_uv=False)
    assert np.allclose(reactions.cond[0], singular[:, 0] / singular[:, -1], rtol=1e-12, atol=0)
    assert np.all(np.isfinite(reactions.cond)) and not reactions.ill.any()
