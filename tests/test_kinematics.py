"""Kinematics (eqs. 1-4) and quintic planning: closed-form answers."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.kinematics import forward_kinematics, inverse_kinematics, jacobian
from controllers.trajectory import TASKS, Task, get_task, quintic

L1 = L2 = 0.4


@pytest.mark.parametrize("elbow", [1, -1])
def test_fk_of_ik_is_identity_over_the_workspace(elbow):
    r = np.linspace(0.02, 0.79, 25)
    a = np.linspace(-np.pi, np.pi, 37)
    rr, aa = np.meshgrid(r, a)
    p = np.stack([rr * np.cos(aa), rr * np.sin(aa)], axis=-1)
    q = inverse_kinematics(p, L1, L2, elbow=elbow)
    np.testing.assert_allclose(forward_kinematics(q, L1, L2), p, atol=1e-12)
    assert np.all(elbow * q[..., 1] >= 0)


def test_ik_with_unequal_links_and_branches_differ():
    p = np.array([0.45, 0.2])
    qa = inverse_kinematics(p, 0.5, 0.3, elbow=1)
    qb = inverse_kinematics(p, 0.5, 0.3, elbow=-1)
    np.testing.assert_allclose(forward_kinematics(qa, 0.5, 0.3), p, atol=1e-12)
    np.testing.assert_allclose(forward_kinematics(qb, 0.5, 0.3), p, atol=1e-12)
    assert qa[1] == pytest.approx(-qb[1])


@pytest.mark.parametrize("point", [(0.81, 0.0), (0.0, -0.9), (0.05, 0.0)])
def test_unreachable_targets_raise_naming_point_and_annulus(point):
    l2 = 0.4 if point != (0.05, 0.0) else 0.3  # inner radius 0.1 m for unequal links
    with pytest.raises(ValueError, match=r"not reachable.*radii in \["):
        inverse_kinematics(point, 0.4, l2)


def test_ik_rejects_nan_and_bad_branch():
    with pytest.raises(ValueError, match="nan"):
        inverse_kinematics([np.nan, 0.1], L1, L2)
    with pytest.raises(ValueError, match="elbow"):
        inverse_kinematics([0.3, 0.1], L1, L2, elbow=0)


@given(st.floats(-3, 3), st.floats(-3, 3))
def test_jacobian_matches_finite_differences(q1, q2):
    q = np.array([q1, q2])
    eps = 1e-6
    num = np.stack(
        [
            (forward_kinematics(q + eps * e, L1, L2) - forward_kinematics(q - eps * e, L1, L2)) / (2 * eps)
            for e in np.eye(2)
        ],
        axis=-1,
    )
    np.testing.assert_allclose(jacobian(q, L1, L2), num, atol=1e-8)


@pytest.mark.parametrize("duration", [0.7, 3.0, 10.0])
def test_quintic_endpoints_and_peak_velocity(duration):
    start, end = np.array([0.5, 0.1]), np.array([0.2, -0.05])
    t = np.linspace(0.0, duration, 20001)
    p, v, a = quintic(t, start, end, duration)
    np.testing.assert_allclose(p[0], start, atol=1e-15)
    np.testing.assert_allclose(p[-1], end, atol=1e-15)
    np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-15)
    np.testing.assert_allclose(a[[0, -1]], 0.0, atol=1e-13)
    h = end - start
    np.testing.assert_allclose(np.abs(v).max(axis=0), 1.875 * np.abs(h) / duration, rtol=1e-8)
    np.testing.assert_allclose(np.abs(a).max(axis=0), 5.7735 * np.abs(h) / duration**2, rtol=1e-4)
    # velocity and acceleration are the derivatives of position
    np.testing.assert_allclose(np.gradient(p[:, 0], t), v[:, 0], atol=1e-6 * abs(h[0]) / duration)


def test_multi_segment_task_is_continuous_and_rests_at_waypoints():
    task = Task(
        waypoints=((0.5, 0.0), (0.3, 0.2), (0.2, 0.0)),
        durations=(2.0, 3.0),
        hold_start=0.5,
        hold_end=1.0,
    )
    assert task.total_time == pytest.approx(6.5)
    t = np.linspace(0, task.total_time, 6501)
    p, v, _ = task.evaluate(t)
    assert np.max(np.abs(np.diff(p, axis=0))) < 1e-3
    for tw, wp in [
        (0.0, (0.5, 0.0)),
        (0.5, (0.5, 0.0)),
        (2.5, (0.3, 0.2)),
        (5.5, (0.2, 0.0)),
        (6.5, (0.2, 0.0)),
    ]:
        pw, vw, _ = task.evaluate(tw)
        np.testing.assert_allclose(pw, wp, atol=1e-12)
        np.testing.assert_allclose(vw, 0.0, atol=1e-12)


def test_paper_presets_and_task_round_trip():
    assert TASKS["identification"].waypoints == ((0.4, 0.0), (0.3, 0.0))
    assert TASKS["reach_ac"].waypoints == ((0.5, 0.0), (0.2, 0.0))
    assert TASKS["reach_ac"].total_time == 10.0
    task = TASKS["reach_ac"]
    assert Task.from_dict(task.to_dict()) == task
    assert get_task("reach_ac") is task
    with pytest.raises(ValueError, match="unknown task preset 'nope'"):
        get_task("nope")
    with pytest.raises(ValueError, match="unknown task key"):
        Task.from_dict({**task.to_dict(), "speed": 1})
    with pytest.raises(ValueError, match="duration"):
        Task(waypoints=((0.5, 0.0), (0.2, 0.0)), durations=(-1.0,))


def test_scalar_fast_path_equals_the_array_path():
    task = Task(
        waypoints=((0.5, 0.0), (0.3, 0.2), (0.2, 0.0)), durations=(2.0, 3.0), hold_start=0.5, hold_end=1.0
    )
    ts = np.concatenate([np.linspace(-1, 8, 901), [0.5, 2.5, 5.5, 6.5]])
    p, v, a = task.evaluate(ts)
    for i, t in enumerate(ts):
        ps, vs, as_ = task.evaluate(float(t))
        np.testing.assert_allclose(ps, p[i], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(vs, v[i], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(as_, a[i], rtol=1e-12, atol=1e-13)
