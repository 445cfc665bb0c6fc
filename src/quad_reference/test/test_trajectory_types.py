"""Tests of the trajectory types: exact derivatives (to the jerk), the shapes, the minimum-snap optimum, the
CSV reader's errors, the parameters, and the feasibility rule."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quad_common.params import ParameterError, read_parameter_file
from quad_reference.axes import Jerk
from quad_reference.feasibility import Envelope, first_violation, tick_times
from quad_reference.params import REFERENCE_SCHEMA, reference_from_params
from quad_reference.periodic import Circle, Lissajous
from quad_reference.polynomial import PiecewisePolynomial, TimedTrajectory, fit_spline
from quad_reference.samples_file import SamplesFileError, read_samples
from quad_reference.trajectory import AxisReference, ReferenceSample, ReferenceTrajectory

CONFIG = Path(__file__).resolve().parents[2] / "quad_bringup" / "config"
AXES = ("x", "y", "z", "psi")
TOUR_TIMES = (0.0, 3.0, 6.0, 9.0, 12.0, 15.0)
TOUR = ((0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.5, 0.0), (1.0, 1.0, 0.5, 0.5), (0.0, 1.0, 0.5, 0.5),
        (0.0, 0.0, 0.5, 0.0), (0.0, 0.0, 0.0, 0.0))


def _config_values(**changes):
    values = read_parameter_file(CONFIG / "reference.yaml")["reference"]
    values.update(changes)
    return values


TRAJECTORIES = {
    "steps_sine": ReferenceTrajectory.paper(),
    "circle": Circle((0.3, -0.2, 1.0), 0.8, -0.7, 0.4, 0.2),
    "lissajous": Lissajous((0.1, 0.2, 0.3, 0.1), (1.0, 0.5, 0.2, 0.3), 0.6, (1.0, 2.0, 3.0, 1.0), (0.1, 0.0, 0.5, 0.2)),
    "minimum_snap": TimedTrajectory(TOUR_TIMES, TOUR, "minimum_snap"),
    "minimum_jerk": TimedTrajectory(TOUR_TIMES, TOUR, "minimum_jerk"),
}


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_derivatives_to_the_jerk_match_finite_differences(name):
    trajectory, h = TRAJECTORIES[name], 1e-5
    for t in (0.37, 1.7, 4.2, 6.01, 8.05, 11.3, 14.2):  # away from knots and step times
        now, before, after = trajectory.evaluate(t), trajectory.evaluate(t - h), trajectory.evaluate(t + h)
        jerk = trajectory.jerk(t)
        for a in AXES:
            value, rate = getattr(now, a), getattr(now, a + "_dot")
            assert rate == pytest.approx((getattr(after, a) - getattr(before, a)) / (2 * h), abs=1e-7), (t, a)
            acc = (getattr(after, a + "_dot") - getattr(before, a + "_dot")) / (2 * h)
            assert getattr(now, a + "_ddot") == pytest.approx(acc, abs=1e-6), (t, a)
            j = (getattr(after, a + "_ddot") - getattr(before, a + "_ddot")) / (2 * h)
            assert getattr(jerk, a) == pytest.approx(j, abs=1e-5), (t, a, value)


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_array_times_match_scalar_evaluation(name):
    trajectory = TRAJECTORIES[name]
    times = np.linspace(-1.0, 17.0, 181)  # before the start and after the end as well
    vec, vec_jerk = trajectory.evaluate(times), trajectory.jerk(times)
    for i, t in enumerate(times):
        scalar, jerk = trajectory.evaluate(float(t)), trajectory.jerk(float(t))
        for field in ReferenceSample._fields:
            assert getattr(vec, field)[i] == pytest.approx(getattr(scalar, field), abs=1e-12), (t, field)
        for field in Jerk._fields:
            assert getattr(vec_jerk, field)[i] == pytest.approx(getattr(jerk, field), abs=1e-12), (t, field)


def test_circle_keeps_its_radius_and_speed():
    c = Circle((0.3, -0.2, 1.0), 0.8, -0.7, 0.4, 0.2)
    t = np.linspace(0.0, 20.0, 401)
    s = c.evaluate(t)
    assert np.allclose(np.hypot(s.x - 0.3, s.y + 0.2), 0.8, atol=1e-14)
    assert np.allclose(np.hypot(s.x_dot, s.y_dot), 0.8 * 0.7, atol=1e-14)
    assert np.allclose(np.hypot(s.x_ddot, s.y_ddot), 0.8 * 0.49, atol=1e-14)  # centripetal r w^2
    assert np.all(s.z == 1.0) and np.all(s.psi == 0.2) and np.all(s.z_dot == 0.0)
    start = c.evaluate(0.0)  # theta(0) = phase: x = c_x + r cos(0.4)
    assert (start.x, start.y) == pytest.approx((0.3 + 0.8 * math.cos(0.4), -0.2 + 0.8 * math.sin(0.4)), abs=1e-15)


def test_the_figure8_closes_after_one_period_and_crosses_its_centre():
    f8 = Lissajous((0.0,) * 4, (1.0, 0.5, 0.0, 0.0), 0.5, (1.0, 2.0, 1.0, 1.0), (0.0,) * 4)
    period = 2 * math.pi / 0.5
    a, b = f8.evaluate(1.3), f8.evaluate(1.3 + period)
    assert tuple(b) == pytest.approx(tuple(a), abs=1e-12)
    s = f8.evaluate(np.linspace(0.0, period, 1001))
    assert s.x.max() == pytest.approx(1.0, abs=1e-5) and s.y.max() == pytest.approx(0.5, abs=1e-5)
    half = f8.evaluate(period / 2)  # back at the centre, the other lobe next
    assert (half.x, half.y) == pytest.approx((0.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("method, continuous_to", [("minimum_snap", 6), ("minimum_jerk", 4)])
def test_the_spline_passes_the_points_at_rest_at_the_ends_and_is_smooth(method, continuous_to):
    times, values = np.array(TOUR_TIMES), np.array(TOUR)
    axes = fit_spline(times, values, method)
    for a, poly in enumerate(axes):
        for t, v in zip(times, values[:, a]):
            assert poly.values(float(t))[0] == pytest.approx(v, abs=1e-12)
        for end in (times[0], times[-1]):
            _, rate, acc = poly.values(float(end))
            assert abs(rate) < 1e-12 and abs(acc) < 1e-12
            if method == "minimum_snap":
                assert abs(poly.jerk(float(end))) < 1e-12
        # held outside the times, at rest
        assert poly.values(-1.0) == (pytest.approx(values[0, a], abs=1e-12), 0.0, 0.0)
        assert poly.values(20.0) == (pytest.approx(values[-1, a], abs=1e-12), 0.0, 0.0)
        degree = poly._coefficients.shape[-1] - 1
        assert degree == 2 * continuous_to // 2 + 1
        for seg in range(len(times) - 2):  # every derivative up to `continuous_to` agrees at interior points
            width = poly.breakpoints[seg + 1] - poly.breakpoints[seg]
            left = np.polynomial.polynomial.Polynomial(poly._coefficients[0, seg])
            right = np.polynomial.polynomial.Polynomial(poly._coefficients[0, seg + 1])
            for d in range(continuous_to + 1):
                assert left.deriv(d)(width) == pytest.approx(right.deriv(d)(0.0), rel=1e-7, abs=1e-7), (a, seg, d)
            if method == "minimum_jerk":  # and no more: the 5th derivative jumps
                assert abs(left.deriv(5)(width) - right.deriv(5)(0.0)) > 1e-3 or a == 3


def _minimum_snap_qp(times, values):
    """The minimum-snap problem solved directly: per segment a degree-7 polynomial in local time; minimise
    the sum of integral (p'''')^2 subject to the points, continuity of p', p'', p''' at interior points
    and p' = p'' = p''' = 0 at both ends (KKT system, NumPy only)."""
    n = len(times) - 1
    widths = np.diff(times)

    def row(order, tau):  # d^order/dtau^order of [1, tau, ..., tau^7]
        return np.array([math.perm(k, order) * tau ** (k - order) if k >= order else 0.0 for k in range(8)])

    cost = np.zeros((8 * n, 8 * n))
    for i, w in enumerate(widths):
        for j in range(4, 8):
            for k in range(4, 8):
                cost[8 * i + j, 8 * i + k] = math.perm(j, 4) * math.perm(k, 4) * w ** (j + k - 7) / (j + k - 7)
    rows, rhs = [], []
    for i, w in enumerate(widths):
        for tau, y in ((0.0, values[i]), (w, values[i + 1])):
            r = np.zeros(8 * n)
            r[8 * i:8 * i + 8] = row(0, tau)
            rows.append(r)
            rhs.append(y)
    for i in range(n - 1):
        for order in (1, 2, 3):
            r = np.zeros(8 * n)
            r[8 * i:8 * i + 8] = row(order, widths[i])
            r[8 * (i + 1):8 * (i + 1) + 8] = -row(order, 0.0)
            rows.append(r)
            rhs.append(0.0)
    for order in (1, 2, 3):
        for segment, tau in ((0, 0.0), (n - 1, widths[-1])):
            r = np.zeros(8 * n)
            r[8 * segment:8 * segment + 8] = row(order, tau)
            rows.append(r)
            rhs.append(0.0)
    a = np.array(rows)
    kkt = np.block([[2 * cost, a.T], [a, np.zeros((len(rows), len(rows)))]])
    solution = np.linalg.solve(kkt, np.concatenate([np.zeros(8 * n), rhs]))
    return solution[:8 * n].reshape(n, 8)


def test_the_minimum_snap_spline_is_the_quadratic_programs_optimum():
    times = np.array([0.0, 1.0, 2.5, 3.0, 5.0])
    values = np.array([0.0, 1.0, -0.5, 0.2, 1.5])
    qp = _minimum_snap_qp(times, values)
    ours = fit_spline(times, values[:, None], "minimum_snap")[0]
    reference = PiecewisePolynomial(times, qp)
    for t in np.linspace(0.0, 5.0, 101):
        assert ours.values(float(t)) == pytest.approx(reference.values(float(t)), abs=1e-8)


def _write(tmp_path, text, name="traj.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_csv_file_with_header_comments_and_blank_lines_is_read(tmp_path):
    path = _write(tmp_path, "t, x, y, z, psi\n# a comment\n0,0,0,0,0\n\n1.5, 1, 2, 3, 0.5\n3,0,0,0,0\n")
    times, points = read_samples(path)
    assert times.tolist() == [0.0, 1.5, 3.0]
    assert points[1].tolist() == [1.0, 2.0, 3.0, 0.5]


@pytest.mark.parametrize("text, message", [
    ("t,x,y,z,psi\n0,0,0,0,0\n1,0,0,0\n", "line 3: expected 5 comma-separated numbers"),
    ("0,0,0,0,0\n1,0,zero,0,0\n", "line 2: not a number"),
    ("0,0,0,0,0\n1,0,nan,0,0\n", "line 2: values must be finite"),
    ("0,0,0,0,0\n2,0,0,0,0\n1,0,0,0,0\n", "line 3: time 1.0 s does not come after the previous row's 2.0 s"),
    ("0,0,0,0,0\n0,1,0,0,0\n", "line 2: time 0.0 s does not come after"),
    ("# nothing\n0,0,0,0,0\n", "needs at least 2 points, got 1"),
    ("", "needs at least 2 points, got 0"),
])
def test_a_bad_csv_file_is_refused_naming_the_line(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(SamplesFileError) as err:
        read_samples(path)
    assert message in str(err.value) and str(path) in str(err.value)


def test_an_unreadable_csv_file_is_refused(tmp_path):
    with pytest.raises(SamplesFileError, match="cannot be read"):
        read_samples(tmp_path / "missing.csv")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(SamplesFileError, match="not text"):
        read_samples(tmp_path / "bin.csv")


def test_the_type_parameter_chooses_the_trajectory(tmp_path):
    assert isinstance(reference_from_params(REFERENCE_SCHEMA.validate(_config_values())), ReferenceTrajectory)
    for kind, cls in (("circle", Circle), ("lissajous", Lissajous), ("waypoints", TimedTrajectory)):
        values = REFERENCE_SCHEMA.validate(_config_values(**{"trajectory.type": kind}))
        assert isinstance(reference_from_params(values), cls)
    path = _write(tmp_path, "0,0,0,0,0\n1,1,0,0,0\n2,0,0,0,0\n")
    values = REFERENCE_SCHEMA.validate(_config_values(**{"trajectory.type": "csv", "csv.file": str(path)}))
    trajectory = reference_from_params(values)
    assert isinstance(trajectory, TimedTrajectory) and trajectory.method == "minimum_jerk"
    assert trajectory.evaluate(1.0).x == pytest.approx(1.0, abs=1e-12)
    # a CSV and the same points as waypoints with the same method are the same trajectory
    same = reference_from_params(REFERENCE_SCHEMA.validate(_config_values(**{
        "trajectory.type": "waypoints", "waypoints.method": "minimum_jerk", "waypoints.time_s": [0, 1, 2],
        "waypoints.x": [0, 1, 0], "waypoints.y": [0, 0, 0], "waypoints.z": [0, 0, 0], "waypoints.psi": [0, 0, 0]})))
    assert same.evaluate(0.7) == trajectory.evaluate(0.7)


@pytest.mark.parametrize("changes, param, message", [
    ({"trajectory.type": "waypoints", "waypoints.time_s": [0.0, 2.0, 1.0], "waypoints.x": [0, 0, 0],
      "waypoints.y": [0, 0, 0], "waypoints.z": [0, 0, 0], "waypoints.psi": [0, 0, 0]},
     "waypoints.time_s", "strictly increasing: point 2 at t = 1.0 s"),
    ({"trajectory.type": "waypoints", "waypoints.time_s": [0.0], "waypoints.x": [0], "waypoints.y": [0],
      "waypoints.z": [0], "waypoints.psi": [0]}, "waypoints.time_s", "at least 2 points"),
    ({"trajectory.type": "waypoints", "waypoints.x": [0.0, 1.0, 2.0]}, "waypoints.x", "one value per entry"),
    ({"trajectory.type": "csv"}, "csv.file", "must name a CSV file"),
    ({"trajectory.type": "csv", "csv.file": "/nonexistent/t.csv"}, "csv.file", "cannot be read"),
    ({"trajectory.type": "circle", "circle.radius_m": 0.0}, "circle.radius_m", "must be float in [1e-12, 1e+06]"),
    ({"trajectory.type": "spiral"}, "trajectory.type", "must be one of steps_sine, circle"),
    ({"lissajous.frequency_ratio": [1.0, -2.0, 1.0, 1.0]}, "lissajous.frequency_ratio", "must be"),
])
def test_bad_trajectory_parameters_are_refused_naming_the_parameter(changes, param, message):
    with pytest.raises(ParameterError) as err:
        REFERENCE_SCHEMA.validate(_config_values(**changes))
    assert err.value.param == param and message in err.value.rule


def test_a_types_rules_apply_only_while_it_is_chosen(tmp_path):
    # inconsistent waypoints are fine while the paper's reference is chosen (so --set can fix them first)
    REFERENCE_SCHEMA.validate(_config_values(**{"waypoints.x": [0.0, 1.0, 2.0]}))
    bad = _write(tmp_path, "0,0,0,0,0\n0,0,0,0,0\n")
    with pytest.raises(ParameterError, match="line 2"):
        REFERENCE_SCHEMA.validate(_config_values(**{"trajectory.type": "csv", "csv.file": str(bad)}))


ENVELOPE = Envelope(gravity=9.81, max_tilt_rad=0.6, vz_min=-7.848, vz_max=19.62, true_mass=0.486,
                    max_thrust_n=4 * 2.9842e-5 * 1000.0 ** 2, max_abs_position_m=50.0, max_speed_m_s=50.0,
                    max_rate_rad_s=50.0)


def test_the_paper_reference_and_the_shipped_examples_are_flyable():
    times = tick_times(15.0, 500.0)
    assert times.size == 7501 and times[-1] == 15.0
    for trajectory in TRAJECTORIES.values():
        assert first_violation(trajectory, times, ENVELOPE) is None


@pytest.mark.parametrize("trajectory, message", [
    (Circle((0, 0, 0), 1.0, 3.0), "needs 0.7424 rad of tilt"),  # r w^2 = 9 m/s^2: atan(9 / 9.81)
    (Lissajous((0,) * 4, (0.0, 0.0, 1.0, 0.0), 3.2, (1.0,) * 4, (0.0,) * 4),
     "below attitude_controller mapping.vz_min"),
    (ReferenceTrajectory(z=AxisReference(step_values=(6.0,))),
     "needs z_d'' = 24 m/s^2, above attitude_controller mapping.vz_max"),
    (Circle((60.0, 0, 0), 1.0, 0.1), "beyond plant limits.max_abs_position_m = 50"),
    (Lissajous((0,) * 4, (0.0, 0.0, 0.0, 30.0), 2.0, (1.0,) * 4, (0.0,) * 4), "needs |psi_d'| = 60 rad/s"),
])
def test_a_trajectory_beyond_the_vehicle_is_refused_with_the_time_and_the_limit(trajectory, message):
    problem = first_violation(trajectory, tick_times(15.0, 500.0), ENVELOPE)
    assert problem is not None and message in problem and "the vehicle cannot fly this trajectory" in problem


def test_thrust_and_speed_limits():
    heavy = Envelope(**{**ENVELOPE.__dict__, "true_mass": 20.0})
    assert "N of thrust, beyond the rotors'" in first_violation(Circle((0, 0, 0), 1.0, 0.5), tick_times(1, 500), heavy)
    slow = Envelope(**{**ENVELOPE.__dict__, "max_speed_m_s": 0.3})
    assert "speed of 0.5 m/s" in first_violation(Circle((0, 0, 0), 1.0, 0.5), tick_times(1, 500), slow)
