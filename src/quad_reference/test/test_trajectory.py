"""Tests of the reference generator: exact derivatives, settling, continuity, the paper's raw signals."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quad_common.params import ParameterError, read_parameter_file
from quad_reference.params import REFERENCE_SCHEMA, reference_from_params
from quad_reference.trajectory import AxisReference, ReferenceSample, ReferenceTrajectory

CONFIG = Path(__file__).resolve().parents[2] / "quad_bringup" / "config"
AXES = ("x", "y", "z", "psi")
PAPER = ReferenceTrajectory.paper()


def _config_values():
    return read_parameter_file(CONFIG / "reference.yaml")["reference"]


def test_derivatives_match_finite_differences():
    h = 1e-5
    # away from the step instants (the filtered acceleration jumps there), and before t = 0
    for t in (-0.5, 0.3, 1.7, 3.9, 4.2, 6.0, 8.05, 11.3, 14.9):
        now, before, after = PAPER.evaluate(t), PAPER.evaluate(t - h), PAPER.evaluate(t + h)
        for a in AXES:
            vel = (getattr(after, a) - getattr(before, a)) / (2 * h)
            acc = (getattr(after, a + "_dot") - getattr(before, a + "_dot")) / (2 * h)
            assert getattr(now, a + "_dot") == pytest.approx(vel, abs=1e-7), (t, a)
            assert getattr(now, a + "_ddot") == pytest.approx(acc, abs=1e-6), (t, a)


def test_settles_after_a_step():
    w = 2.0
    ref = ReferenceTrajectory(x=AxisReference(step_times=(0.0, 5.0), step_values=(1.0, -0.5), initial=0.25),
                              natural_frequency_rad_s=w)
    # w tau = 9.98 before the second step: the residual 0.75 (1 + w tau) e^{-w tau} is 3.8e-4
    s = ref.evaluate(4.99)
    assert abs(s.x - 1.0) < 1e-3 and abs(s.x_dot) < 1e-3 and abs(s.x_ddot) < 2e-3
    s = ref.evaluate(40.0)
    assert s.x == pytest.approx(-0.5, abs=1e-12) and abs(s.x_dot) < 1e-20 and abs(s.x_ddot) < 1e-20
    assert (s.y, s.z, s.psi) == (0.0, 0.0, 0.0)  # axes not given are constant 0
    # the exact step response at one point: s(tau) = 1 - (1 + w tau) e^{-w tau}
    tau = 0.7
    expected = 0.25 + 0.75 * (1 - (1 + w * tau) * math.exp(-w * tau))
    assert ref.evaluate(tau).x == pytest.approx(expected, rel=1e-14)
    # critically damped: no overshoot on the way
    xs = ref.evaluate(np.linspace(0.0, 4.99, 2000)).x
    assert np.all(np.diff(xs) >= 0.0) and xs.max() <= 1.0


def test_filter_starts_at_rest_before_zero():
    ref = ReferenceTrajectory(x=AxisReference(step_times=(0.0,), step_values=(2.0,), initial=0.5))
    s = ref.evaluate(-1.0)
    assert (s.x, s.x_dot, s.x_ddot) == (0.5, 0.0, 0.0)
    s = ref.evaluate(0.0)
    assert (s.x, s.x_dot) == (0.5, 0.0) and s.x_ddot == pytest.approx(4.0 * 1.5)  # w^2 * jump


def test_prefilter_is_continuous_at_step_times():
    eps = 1e-9
    for t_step in (0.0, 4.0, 8.0):
        left, right = PAPER.evaluate(t_step - eps), PAPER.evaluate(t_step + eps)
        for a in ("x", "y"):
            assert getattr(right, a) == pytest.approx(getattr(left, a), abs=1e-8)
            assert getattr(right, a + "_dot") == pytest.approx(getattr(left, a + "_dot"), abs=1e-7)
    # while the raw reference jumps there
    assert PAPER.raw(4.0 + eps).x - PAPER.raw(4.0 - eps).x == pytest.approx(-0.2)


def test_raw_is_the_papers_piecewise_reference():
    for t in np.linspace(0.0, 15.0, 301):
        t = float(t)
        r = PAPER.raw(t)
        x_d = 1.0 if t < 4.0 else (0.8 if t < 8.0 else 0.4)  # the paper's 1 / 0.8 / 0.4, switching at 4 and 8
        y_d = 0.8 if t < 8.0 else 0.3
        assert r.x == x_d and r.y == y_d
        assert r.z == pytest.approx(math.sin(t), abs=1e-15)
        assert r.psi == pytest.approx(math.sin(0.8 * t), abs=1e-15)
        assert r.z_dot == pytest.approx(math.cos(t), abs=1e-15)
        assert r.psi_ddot == pytest.approx(-0.64 * math.sin(0.8 * t), abs=1e-15)
        assert r.x_dot == 0.0 and r.y_ddot == 0.0
    assert PAPER.raw(-1.0).x == 0.0  # before t = 0: the initial value


def test_unfiltered_axes_are_exact_and_filtered_axes_follow_the_steps():
    s = PAPER.evaluate(2.0)
    assert s.z == pytest.approx(math.sin(2.0), abs=1e-15) and s.psi == pytest.approx(math.sin(1.6), abs=1e-15)
    assert s.psi_dot == pytest.approx(0.8 * math.cos(1.6), abs=1e-15)
    # at w = 2 rad/s the prefilter's residual after 4 s is (1 + 8) e^{-8} = 0.3% of a step
    assert 0.99 < PAPER.evaluate(3.9).x < 1.0 and PAPER.evaluate(7.9).x == pytest.approx(0.8, abs=2e-3)
    assert PAPER.evaluate(15.0).y == pytest.approx(0.3, abs=1e-4)


def test_array_times_match_scalar_evaluation():
    t = np.linspace(-1.0, 15.0, 777)
    vec, raw = PAPER.evaluate(t), PAPER.raw(t)
    for i, tk in enumerate(t):
        scalar, scalar_raw = PAPER.evaluate(float(tk)), PAPER.raw(float(tk))
        for field in ReferenceSample._fields:
            assert getattr(vec, field)[i] == pytest.approx(getattr(scalar, field), abs=1e-14)
            assert getattr(raw, field)[i] == pytest.approx(getattr(scalar_raw, field), abs=1e-14)


def test_reference_yaml_is_the_paper_scenario():
    ref = reference_from_params(REFERENCE_SCHEMA.validate(_config_values()))
    assert ref.natural_frequency_rad_s == 2.0
    for t in (0.0, 0.37, 4.0, 7.5, 8.0, 12.25):
        assert ref.evaluate(t) == PAPER.evaluate(t)
        assert ref.raw(t) == PAPER.raw(t)


@pytest.mark.parametrize("name, value", [
    ("x.step_times", [0.5, 4.0, 8.0]),    # must start at 0
    ("x.step_times", [0.0, 8.0, 4.0]),    # must increase
    ("y.step_values", [0.8]),             # length must match
    ("prefilter.natural_frequency_rad_s", 0.0),
    ("z.sine_frequency_rad_s", -1.0),
])
def test_reference_params_reject_bad_values(name, value):
    values = _config_values()
    values[name] = value
    with pytest.raises(ParameterError) as err:
        REFERENCE_SCHEMA.validate(values)
    assert err.value.param == name
