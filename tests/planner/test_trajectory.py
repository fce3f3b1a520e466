"""Decision vector layout, the interval-proportional mapping, and joint derivatives of a trajectory."""

from __future__ import annotations

import numpy as np
import pytest

from dockctl.host.planning.paper_frame import paper_to_ours
from dockctl.host.errors import InputError
from dockctl.host.planning import Evaluator, Layout, PlannerOptions, decode, scale_time
from dockctl.host.planning.trajectory import control_points


def test_layout_sizes() -> None:
    lay = Layout()
    assert (lay.n_free, lay.n_spans, lay.n_control, lay.n_var) == (5, 6, 11, 42)
    assert Layout(9).n_var == 70
    xl, xu = lay.bounds(450.0)
    assert xl.shape == xu.shape == (42,) and np.all(xl < xu) and xu[-1] == 450.0
    with pytest.raises(InputError):
        Layout(0)


def test_mapping_orders_free_points_strictly_inside(paper) -> None:
    lay = Layout()
    rng = np.random.default_rng(3)
    xl, xu = lay.bounds(450.0)
    X = rng.uniform(xl, xu, (50, lay.n_var))
    s, g = paper.start_pose.as_array(), paper.goal_pose.as_array()
    c = control_points(lay, s, g, X)
    assert c.shape == (50, 11, 6)
    assert np.all(c[:, :3] == s) and np.all(c[:, -3:] == g)
    frac = (c - s) / (g - s)  # every coordinate of the paper move changes
    assert np.all(np.diff(frac, axis=1) >= 0)
    assert np.all(frac[:, 3:8] > 0) and np.all(frac[:, 3:8] < 1)  # c_7 is not the goal


def test_paper_control_points_are_representable(paper) -> None:
    """The paper's §3.2 control points sit strictly between P_ini and P_fin: the honest mapping."""
    d = np.array(
        [
            [498.392, 156.987, 1218.137, 1.862, 1.375, 3.124],
            [482.392, 149.987, 1216.137, 1.662, 2.075, 4.319],
            [476.610, 141.460, 1214.867, 1.204, 3.324, 5.022],
            [472.029, 138.027, 1213.086, 0.972, 4.262, 5.961],
            [468.052, 129.004, 1211.713, 0.428, 5.751, 6.083],
        ]
    )
    d = paper_to_ours(d)  # printed in the paper's frame, like the scenario
    s, g = paper.start_pose.as_array(), paper.goal_pose.as_array()
    frac = (d - s) / (g - s)
    inc = np.diff(np.vstack([np.zeros(6), frac, np.ones(6)]), axis=0)
    assert np.all(inc > 0)
    x = np.concatenate([inc.ravel(), [10.164, 4.215, 3.920, 2.968, 2.392, 6.778]])
    c = control_points(Layout(), s, g, x[None])[0]
    assert c[3:8] == pytest.approx(d, abs=1e-9)


def test_decode_and_time(paper_mech, paper) -> None:
    ev = Evaluator(paper_mech, paper.start_pose, paper.goal_pose)
    x = np.concatenate([np.full(36, 0.5), [5.0, 4, 3, 3, 4, 5]])
    traj = ev.decode(x)
    assert traj.duration_s == pytest.approx(24.0)
    grid = traj.time_grid(0.01)
    assert grid[0] == 0 and grid[-1] == traj.duration_s and len(grid) == 2401
    q = traj.joint_jets(np.array([0.0, traj.duration_s]))
    assert q[0][0] == pytest.approx(ev.start_joints) and q[0][1] == pytest.approx(ev.goal_joints)
    for k in (1, 2):
        assert q[k] == pytest.approx(np.zeros((2, 8)), abs=1e-12)
    with pytest.raises(InputError):
        decode(paper_mech, ev.layout, ev.start, ev.goal, x[:-1])
    bad = x.copy()
    bad[-1] = -1
    with pytest.raises(InputError):
        ev.decode(bad)


def test_joint_derivatives_against_finite_differences(paper_mech, paper) -> None:
    ev = Evaluator(paper_mech, paper.start_pose, paper.goal_pose)
    rng = np.random.default_rng(5)
    xl, xu = ev.bounds()
    x = rng.uniform(xl, xu)
    x[ev.layout.time_slice] = rng.uniform(3, 10, 6)
    traj = ev.decode(x)
    # interior points away from knots (the 4th derivative jumps there; FD of jerk needs smoothness)
    t = np.linspace(0.3, traj.duration_s - 0.3, 57)
    knots = traj.knots_s[6:11]
    t = t[np.min(np.abs(t[:, None] - knots[None]), axis=1) > 0.01]
    h = 1e-3
    jets = traj.joint_jets(t)
    plus, minus = traj.joint_jets(t + h), traj.joint_jets(t - h)
    for k in range(1, 4):
        fd = (plus[k - 1] - minus[k - 1]) / (2 * h)
        assert jets[k] == pytest.approx(fd, rel=1e-5, abs=1e-6 * np.abs(jets[k]).max())


def test_scale_time() -> None:
    lay = Layout(3)
    X = np.ones((2, lay.n_var))
    Y = scale_time(lay, X, np.array([2.0, 3.0]))
    assert (
        Y[0, lay.shape_slice].tolist() == [1.0] * 24 and Y[1, lay.time_slice].tolist() == [3.0] * 4
    )
    assert X[0, -1] == 1.0


def test_options_validation() -> None:
    with pytest.raises(InputError):
        PlannerOptions(t_max_s=float("nan"))
    with pytest.raises(InputError):
        PlannerOptions(samples_per_span=2)
    with pytest.raises(InputError):
        PlannerOptions(n_free=0)
