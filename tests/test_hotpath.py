"""The compiled hot path computes what controllers/ (the numpy reference) computes."""

import numpy as np
import pytest

from controllers.admittance import AdmittanceFilter
from controllers.estimation import GrowingLeastSquares, RecursiveLeastSquares, RLSConfig, robust_rls_update
from controllers.identification import HandImpedanceIdentifier
from controllers.kinematics import clamp_to_annulus, forward_kinematics, inverse_kinematics
from controllers.passivity import StiffnessRateLimiter
from rehab_env import hotpath
from rehab_env.env import RehabArmEnv
from rehab_env.human import HumanProfile, Schedule
from rehab_env.reference import ReferenceEpisode

RNG = np.random.default_rng(20261214)


def params(**values):
    p = np.zeros(len(hotpath.PARAMS))
    for name, v in values.items():
        p[hotpath.PARAMS.index(name)] = v
    return p


@pytest.mark.parametrize("enforce", [False, True])
def test_stiffness_limiter_equals_the_reference(enforce):
    ref = StiffnessRateLimiter(5.0, 50.0, 0.01)
    p = params(dt=0.01, tank_damping=ref.damping, growth=ref.growth, tank_max=ref.tank_max, enforce=enforce)
    k, tank = np.array([100.0, 30.0]), ref.tank_initial
    ref.reset(k)
    for _ in range(300):  # jumps both ways, large displacements: the tank runs dry at times
        req = RNG.choice([10.0, 400.0], 2)
        dx, dv = RNG.normal(0, 0.05, 2), RNG.normal(0, 0.1, 2)
        expected = ref(req, dx, dv, enforce)
        k0, k1, tank = hotpath.limit_stiffness(p, req, k, dx, dv, tank)
        k = np.array([k0, k1])
        np.testing.assert_allclose(k, expected, rtol=1e-13, atol=1e-12)
        assert tank == pytest.approx(float(ref.tank), rel=1e-12, abs=1e-14)


def test_admittance_clamp_and_kinematics_equal_the_reference():
    adm = AdmittanceFilter([5.0, 3.0], [50.0, 20.0], 0.01)
    dx, dv = np.zeros(2), np.zeros(2)
    for _ in range(200):
        f, k = RNG.normal(0, 5, 2), RNG.uniform(0, 400, 2)
        expected = adm.step(f, k)
        for a, (m, b) in enumerate(((5.0, 50.0), (3.0, 20.0))):
            dx[a], dv[a] = hotpath.admittance_step(m, b, k[a], 0.01, dx[a], dv[a], f[a])
        np.testing.assert_array_equal(dx, expected)
        np.testing.assert_array_equal(dv, adm.dv)
    for p in RNG.uniform(-0.9, 0.9, (300, 2)):  # inside, outside and across the annulus
        np.testing.assert_allclose(
            hotpath.clamp_to_annulus(*p, 0.02, 0.78), clamp_to_annulus(p, 0.02, 0.78), rtol=0, atol=1e-15
        )
        c = clamp_to_annulus(p, 0.02, 0.78)
        for elbow in (1, -1):
            q = inverse_kinematics(c, 0.4, 0.4, elbow)
            np.testing.assert_allclose(hotpath.inverse_kinematics(*c, 0.4, 0.4, elbow), q, atol=1e-13)
            np.testing.assert_allclose(
                hotpath.forward_kinematics(*q, 0.4, 0.4), forward_kinematics(q, 0.4, 0.4), atol=1e-15
            )


def test_state_variable_filter_equals_the_reference():
    ident = HandImpedanceIdentifier("FFRLS", 0.01, 5.0)
    flt = ident.error_filter
    svf = np.column_stack([flt.Ad, flt.G0, flt.G1])
    u = np.cumsum(RNG.normal(0, 0.01, 500))
    flt.batch_shape = ()
    flt.reset(u[0])
    z = np.array([u[0], 0.0, 0.0, u[0]])
    for v in u[1:]:
        expected = flt.update(v)
        hotpath.svf_update(svf, z, v, 0.01)
        np.testing.assert_allclose(z[:3], expected, rtol=1e-12, atol=1e-15)


def _regression_samples(n):
    phi = RNG.normal(0, [0.01, 0.05], (n, 2))
    y = phi @ np.array([250.0, 12.0]) + RNG.normal(0, 0.1, n)
    return phi, y


def test_rls_and_ffrls_equal_the_reference():
    for lam in (1.0, 0.95):
        ref = RecursiveLeastSquares(2, RLSConfig(lam=lam))
        theta, cov = np.zeros(2), 1e4 * np.eye(2)
        for phi, y in zip(*_regression_samples(400), strict=True):
            ref.update(phi, y)
            hotpath.rls_update(theta, cov, phi[0], phi[1], y, lam)
            np.testing.assert_allclose(theta, ref.theta, rtol=1e-9)
            np.testing.assert_allclose(cov, ref.P, rtol=1e-9, atol=1e-9 * np.abs(ref.P).max())


def test_robust_update_equals_the_reference_with_every_safeguard_active():
    lower, upper = np.array([0.0, 0.0]), np.array([300.0, 500.0])
    theta, cov = np.zeros(2), 1e4 * np.eye(2)
    ref_theta, ref_cov = theta.copy(), cov.copy()
    phi, y = _regression_samples(300)
    phi[100:200] *= 1e-6  # no excitation: the gate freezes, the trace bound would otherwise wind up
    y[250:] += 200.0  # pushes K over the upper bound: projection
    gated = clipped = 0
    for ph, yy in zip(phi, y, strict=True):
        ref_theta, ref_cov = robust_rls_update(
            ref_theta,
            ref_cov,
            ph,
            yy,
            0.95,
            excitation_threshold=1e-8,
            trace_max=1e5,
            lower=lower,
            upper=upper,
        )
        hotpath.robust_rls_update(theta, cov, ph[0], ph[1], yy, 0.95, 1e-8, 1e5, lower, upper)
        np.testing.assert_allclose(theta, ref_theta, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(cov, ref_cov, rtol=1e-9, atol=1e-9 * np.abs(ref_cov).max())
        gated += ph @ ph < 1e-8
        clipped += theta[0] == upper[0]
    assert gated == 100 and clipped > 10  # both safeguards were exercised


def test_growing_least_squares_equals_pinv_also_while_rank_deficient():
    ref = GrowingLeastSquares(2)
    theta, cov, rhs = np.zeros(2), np.zeros((2, 2)), np.zeros(2)
    phi, y = _regression_samples(200)
    phi[:5, 1] = 0.0  # the first samples excite K only: A is singular
    for k, (ph, yy) in enumerate(zip(phi, y, strict=True)):
        ref.update(ph, yy)
        hotpath.ls_update(theta, cov, rhs, ph[0], ph[1], yy)
        np.testing.assert_allclose(theta, ref.theta, rtol=1e-8, atol=1e-10, err_msg=f"sample {k}")
    for a, b, c in (
        (0.0, 0.0, 0.0),
        (2.0, 0.0, 2.0),
        (1.0, 1.0, 1.0),
        (4.0, -2.0, 1.0),
    ):  # zero, isotropic, rank 1
        np.testing.assert_allclose(
            hotpath.pinv_solve_sym2(a, b, c, 0.3, -0.7),
            np.linalg.pinv(np.array([[a, b], [b, c]]), hermitian=True) @ [0.3, -0.7],
            atol=1e-14,
        )


# ---------------------------------------------------------------- a whole episode
# against rehab_env.reference: the same step written with controllers/ and the plant


PERSON = HumanProfile(
    stiffness=(180.0, 90.0),
    damping=(9.0, 5.0),
    mass=(1.5, 1.2),
    intent_gain=0.7,
    intent_lead=0.2,
    effort=1.5,
    stiffness_schedule=Schedule("ramp", value=1.0, end_value=0.5, t_start=2.0, t_end=8.0),
    effort_schedule=Schedule("step", value=1.0, end_value=0.0, t_start=5.005),
)


@pytest.mark.parametrize(
    "env_kwargs",
    [
        {},
        {"estimator": "LS"},
        {"estimator": "RLS", "passivity_filter": True},
        {"estimator": "FFRLS-robust", "action_rate": 20.0},
    ],
)
def test_episode_equals_the_numpy_reference_chain(env_kwargs):
    env = RehabArmEnv(**env_kwargs)
    n = env.n_steps
    actions = RNG.uniform(-1, 1, (n, 2)).astype(np.float32)
    reference = ReferenceEpisode(env_kwargs, PERSON, 3)
    env.reset(seed=3, options={"human": PERSON.to_dict()})
    for k, a in enumerate(actions):
        obs_ref, r_ref = reference.step(a)
        obs, r, *_ = env.step(a)
        # float32 observations: equal to one or two units in the last place
        np.testing.assert_allclose(obs, obs_ref, rtol=3e-7, atol=1e-12, err_msg=f"step {k}")
        assert r == pytest.approx(r_ref, rel=1e-8, abs=1e-12), k
