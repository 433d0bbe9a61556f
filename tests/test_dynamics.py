"""Pinocchio dynamics of the packaged arm against an independent Lagrangian derivation."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from armfuzzy import RobotModel

# Thesis Table 3.2, written here independently of the URDF.
L = (1.0, 1.0, 1.0)
M_LINK = (10.0, 10.0, 10.0)
LC = (0.5, 0.5, 0.5)
I_COM = (125.0, 125.0, 125.0)
G = 9.81


@pytest.fixture(scope="module")
def lagrangian():
    """M(q), C(q, v) v and g(q) of the planar 3R arm, derived symbolically from T - V."""
    q = sp.symbols("q1:4")
    v = sp.symbols("v1:4")
    angles = [q[0], q[0] + q[1], q[0] + q[1] + q[2]]
    omegas = [v[0], v[0] + v[1], v[0] + v[1] + v[2]]
    T = 0
    V = 0
    joint = sp.Matrix([0, 0])
    for i in range(3):
        direction = sp.Matrix([sp.cos(angles[i]), sp.sin(angles[i])])
        com = joint + LC[i] * direction
        com_vel = com.jacobian(q) * sp.Matrix(v)
        T += (
            sp.Rational(1, 2) * M_LINK[i] * (com_vel.T * com_vel)[0]
            + sp.Rational(1, 2) * I_COM[i] * omegas[i] ** 2
        )
        V += M_LINK[i] * G * com[1]
        joint = joint + L[i] * direction
    Mq = sp.hessian(T, v)
    g = sp.Matrix([sp.diff(V, qi) for qi in q])
    # C(q, v) v from the Christoffel symbols of M.
    cv = sp.Matrix(
        [
            sum(
                (sp.diff(Mq[i, j], q[k]) - sp.Rational(1, 2) * sp.diff(Mq[j, k], q[i]))
                * v[j]
                * v[k]
                for j in range(3)
                for k in range(3)
            )
            for i in range(3)
        ]
    )
    return (
        sp.lambdify([q], Mq, "numpy"),
        sp.lambdify([q, v], cv, "numpy"),
        sp.lambdify([q], g, "numpy"),
    )


def _states(rng, n=120):
    return rng.uniform(-np.pi, np.pi, (n, 3)), rng.uniform(-3, 3, (n, 3))


def test_gravity_at_horizontal(robot):
    np.testing.assert_allclose(
        robot.gravity(np.zeros(3)), [441.45, 196.2, 49.05], rtol=0, atol=1e-9
    )


def test_dynamics_match_lagrangian(robot, lagrangian, rng):
    M_fn, cv_fn, g_fn = lagrangian
    qs, vs = _states(rng)
    for q, v in zip(qs, vs):
        g = np.asarray(g_fn(q), dtype=float).ravel()
        np.testing.assert_allclose(
            robot.mass(q), np.asarray(M_fn(q), dtype=float), rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(robot.gravity(q), g, rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            robot.nle(q, v), np.asarray(cv_fn(q, v), dtype=float).ravel() + g, rtol=0, atol=1e-9
        )


def test_gravity_closed_form_of_spec(robot, rng):
    """SPEC section 1: g(q) in terms of c1, c12, c123."""
    for q in rng.uniform(-np.pi, np.pi, (50, 3)):
        c1, c12, c123 = np.cos(q[0]), np.cos(q[0] + q[1]), np.cos(q.sum())
        g3 = c123 * 10 * 0.5
        g2 = c12 * (10 * 0.5 + 10 * 1) + g3
        g1 = c1 * (10 * 0.5 + 20 * 1) + g2
        np.testing.assert_allclose(robot.gravity(q), 9.81 * np.array([g1, g2, g3]), atol=1e-9)


def test_mass_symmetric_positive_definite(robot, rng):
    for q in rng.uniform(-np.pi, np.pi, (100, 3)):
        M = robot.mass(q)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0


def test_aba_equals_inverse_mass_times_residual(robot, rng):
    qs, vs = _states(rng, 100)
    taus = rng.uniform(-500, 500, (100, 3))
    for q, v, tau in zip(qs, vs, taus):
        expected = np.linalg.solve(robot.mass(q), tau - robot.nle(q, v))
        np.testing.assert_allclose(
            robot.forward_dynamics(q, v, tau), expected, rtol=1e-10, atol=1e-9
        )
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, v, expected), tau, rtol=1e-10, atol=1e-8
        )


def test_coriolis_skew_property(robot, rng):
    """Ṁ = C + Cᵀ, with Ṁ by central finite differences along v."""
    qs, vs = _states(rng, 50)
    eps = 1e-6
    for q, v in zip(qs, vs):
        Mdot = (robot.mass(q + eps * v) - robot.mass(q - eps * v)) / (2 * eps)
        C = robot.coriolis(q, v)
        np.testing.assert_allclose(C + C.T, Mdot, atol=1e-6)
        np.testing.assert_allclose(C @ v + robot.gravity(q), robot.nle(q, v), atol=1e-9)


def test_batched_equals_loop(robot, rng):
    qs, vs = _states(rng, 20)
    taus = rng.uniform(-100, 100, (20, 3))
    cases = [
        (robot.mass, (qs,)),
        (robot.gravity, (qs,)),
        (robot.nle, (qs, vs)),
        (robot.coriolis, (qs, vs)),
        (robot.forward_dynamics, (qs, vs, taus)),
        (robot.inverse_dynamics, (qs, vs, taus)),
        (robot.energy, (qs, vs)),
        (robot.fk, (qs,)),
        (robot.jacobian, (qs,)),
        (robot.tool_position, (qs,)),
    ]
    for fn, args in cases:
        batch = fn(*args)
        loop = np.stack([fn(*(a[i] for a in args)) for i in range(20)])
        # Batches go through Pinocchio's ModelPool algorithms: equal up to rounding.
        np.testing.assert_allclose(batch, loop, rtol=1e-13, atol=1e-11, err_msg=fn.__name__)
    # Arbitrary leading axes keep their shape.
    assert robot.mass(qs.reshape(4, 5, 3)).shape == (4, 5, 3, 3)


def test_mass_scale_changes_plant_without_reload(robot):
    arm = robot.copy()
    q = np.array([0.2, -0.4, 0.9])
    g_nominal = arm.gravity(q)
    M_nominal = arm.mass(q)
    arm.set_mass_scale(1.5)
    np.testing.assert_allclose(arm.link_masses, [15, 15, 15])
    np.testing.assert_allclose(arm.gravity(q), 1.5 * g_nominal, rtol=1e-12)
    np.testing.assert_allclose(arm.mass(q), 1.5 * M_nominal, rtol=1e-12)
    arm.set_mass_scale([1.0, 1.0, 1.0])
    np.testing.assert_allclose(arm.gravity(q), g_nominal, rtol=1e-12)
    # The fixture's model was never touched.
    np.testing.assert_allclose(robot.link_masses, [10, 10, 10])


def test_other_urdf_from_example_robot_data():
    """A 6-joint UR5 from example-robot-data loads and gives consistent dynamics."""
    import sysconfig
    from pathlib import Path

    root = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
    urdf = root / "ur_description/urdf/ur5_robot.urdf"
    if not urdf.exists():
        pytest.fail(f"example-robot-data is a test dependency but {urdf} is missing")
    ur5 = RobotModel(urdf, tool_frame="tool0")
    assert ur5.n == 6
    q = np.linspace(-1, 1, 6)
    v = np.linspace(0.5, -0.5, 6)
    tau = np.arange(6.0)
    a = ur5.forward_dynamics(q, v, tau)
    np.testing.assert_allclose(ur5.inverse_dynamics(q, v, a), tau, atol=1e-8)
    assert ur5.jacobian(q).shape == (3, 6)
    with pytest.raises(ValueError, match="3R"):
        ur5.ik([0.3, 0.2, 0.0])
