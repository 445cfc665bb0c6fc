"""The baseline horizontal position laws (AB after [40], ISMC after [45], PX4-style PID) and the bumpless
align() of every position law, the proposed RBFNNBC included."""

import math

import numpy as np
import pytest

from quad_common.law_api import AxisInputs, PositionInputs
from quad_common.mathops import ARRAY, SCALAR
from quad_common.model import QuadrotorParams, coefficients
from quad_common.params import ParameterError
from quad_position_ctrl.baselines import (
    PositionAB,
    PositionABGains,
    PositionISMC,
    PositionISMCGains,
    PositionPID,
    PositionPIDGains,
)
from quad_position_ctrl.params import POSITION_LAWS, POSITION_SCHEMA
from quad_position_ctrl.rbfnnbc import PositionRBFNNBC, RBFNNBCGains

_C = coefficients(QuadrotorParams())
DRAG = (_C.b1, _C.b2)
DT = 0.01
NAMES = ("ab", "ismc", "pid", "rbfnnbc")


# The sourced start values before tuning (docs/tuning.md; the shipped defaults are the tuned ones): the
# figures below were measured with them.
START = {"ab": {"c1": (3.227, 3.227), "c2_initial": (10.0, 10.0)},
         "ismc": {"k1": (4.0, 4.0), "k3": (8.0, 8.0), "k4": (2.5, 2.5)},
         "pid": {"position_gain": (0.95, 0.95), "velocity_gain": (1.8, 1.8), "velocity_integral_gain": (0.4, 0.4)},
         "rbfnnbc": {}}


def make(name, ops=SCALAR, **changes):
    changes = {**START[name], **changes}
    if name == "ab":
        return PositionAB(PositionABGains(**changes), DRAG, ops)
    if name == "ismc":
        return PositionISMC(PositionISMCGains(**changes), DRAG, ops)
    if name == "pid":
        return PositionPID(PositionPIDGains(**changes), ops)
    if name == "rbfnnbc":
        return PositionRBFNNBC(RBFNNBCGains(**changes), ops)
    raise KeyError(name)


def xy(x, x_dot, y, y_dot, x_d, x_d_dot, x_d_ddot, y_d, y_d_dot, y_d_ddot):
    """PositionInputs from the states and references of both axes."""
    return PositionInputs(AxisInputs(x, x_dot, x_d, x_d_dot, x_d_ddot), AxisInputs(y, y_dot, y_d, y_d_dot, y_d_ddot))


def prefiltered_step(t, amplitude, w=2.0):
    """The paper's steps x_d = 1, y_d = 0.8 through a critically damped prefilter (w = 2 rad/s)."""
    decay = math.exp(-w * t)
    return (amplitude * (1.0 - (1.0 + w * t) * decay), amplitude * w * w * t * decay,
            amplitude * w * w * decay * (1.0 - w * t))


def paper_reference(t):
    return prefiltered_step(t, 1.0), prefiltered_step(t, 0.8)


class Loop:
    """chi'' = b chi' + V + D per axis (eqs 1-2), V held over DT (10 Euler substeps)."""

    def __init__(self, law, start=(0.001, 0.001), disturbance=lambda t: 2.0 * math.sin(0.8 * t),
                 reference=paper_reference):
        self.law, self.t = law, 0.0
        self.pos, self.vel = list(start), [0.0, 0.0]
        self.disturbance, self.reference = disturbance, reference
        self.errors, self.last_output = [], None

    def args(self):
        (xd, xdd, xddd), (yd, ydd, yddd) = self.reference(self.t)
        return xy(self.pos[0], self.vel[0], self.pos[1], self.vel[1], xd, xdd, xddd, yd, ydd, yddd)

    def step(self, law=None):
        law = self.law if law is None else law
        args = self.args()
        out = law.update(args, DT)
        self.errors.append((self.t, args.x.position - args.x.reference, args.y.position - args.y.reference))
        h = DT / 10
        for j in range(10):
            d = self.disturbance(self.t + j * h)
            for i in range(2):
                self.vel[i] += h * (DRAG[i] * self.vel[i] + out[i] + d)
                self.pos[i] += h * self.vel[i]
        self.t += DT
        self.last_output = out
        return out

    def run(self, duration):
        for _ in range(int(round(duration / DT))):
            self.step()
        return self

    def late_max(self, after):
        return max(max(abs(ex), abs(ey)) for t, ex, ey in self.errors if t >= after)


# The start values (START): measured 0.058, 0.006 m; PX4's default
# horizontal gains are soft (velocity I = 0.4 1/s^2): 1.29 m against the 2 m/s^2 sinusoid.
@pytest.mark.parametrize("name,bound", [("ab", 0.07), ("ismc", 0.01), ("pid", 1.5)])
def test_each_baseline_tracks_the_prefiltered_steps_under_the_paper_disturbance(name, bound):
    loop = Loop(make(name)).run(15.0)
    assert loop.late_max(5.0) < bound
    assert loop.late_max(10.0) < bound  # not growing


@pytest.mark.parametrize("name", ["ab", "ismc", "pid"])
def test_each_baseline_regulates_an_offset_without_disturbance(name):
    loop = Loop(make(name), start=(0.5, -0.4), disturbance=lambda t: 0.0,
                reference=lambda t: ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))).run(15.0)
    assert loop.late_max(13.0) < 5e-3


def test_the_axes_are_independent_and_use_their_own_gains():
    law = make("ab", c1=(3.0, 6.0))
    vx, vy = law.update(xy(0.1, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), DT)
    assert vx != vy
    same = make("ab", c1=(3.0, 3.0)).update(xy(0.1, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), DT)
    assert same[0] == pytest.approx(vx) and same[1] == pytest.approx(vx)


@pytest.mark.parametrize("name", NAMES)
def test_scalar_and_array_backends_agree_on_a_batch_of_three(name):
    starts = ((0.001, 0.001), (0.3, -0.2), (-0.7, 0.5))
    scalars = [Loop(make(name), start=s) for s in starts]
    batch = make(name, ARRAY)
    pos = [np.array([s[0] for s in starts]), np.array([s[1] for s in starts])]
    vel = [np.zeros(3), np.zeros(3)]
    for k in range(300):
        t = k * DT
        outputs = [loop.step() for loop in scalars]
        (xd, xdd, xddd), (yd, ydd, yddd) = paper_reference(t)
        out = batch.update(xy(pos[0], vel[0], pos[1], vel[1], xd, xdd, xddd, yd, ydd, yddd), DT)
        for i in range(2):
            np.testing.assert_allclose(out[i], [o[i] for o in outputs], rtol=1e-12, atol=1e-12)
        h = DT / 10
        for j in range(10):
            d = 2.0 * math.sin(0.8 * (t + j * h))
            for i in range(2):
                vel[i] = vel[i] + h * (DRAG[i] * vel[i] + out[i] + d)
                pos[i] = pos[i] + h * vel[i]
    np.testing.assert_allclose(pos[0], [loop.pos[0] for loop in scalars], rtol=1e-12, atol=1e-12)


def switch_and_compare(old, new, warmup=3.0):
    loop = Loop(old).run(warmup)
    previous = loop.last_output
    new.align(previous, loop.args())
    first = loop.step(new)
    loop.law = new
    return previous, first, loop


@pytest.mark.parametrize("old_name,new_name", [(a, b) for a in NAMES for b in ("ismc", "pid", "rbfnnbc") if a != b])
def test_align_makes_the_first_output_equal_the_previous_output(old_name, new_name):
    previous, first, loop = switch_and_compare(make(old_name), make(new_name))
    assert first == pytest.approx(previous, rel=1e-9, abs=1e-9)
    loop.run(10.0)
    assert loop.late_max(loop.t - 3.0) < 1.5  # the loop stays closed after the switch


def test_without_align_the_switch_bumps():
    loop = Loop(make("ab")).run(3.0)
    fresh = make("pid").update(loop.args(), DT)
    assert max(abs(a - b) for a, b in zip(fresh, loop.last_output)) > 0.1


def test_ab_align_seeds_its_adaptive_gains_when_the_needed_values_are_in_range():
    previous, first, _ = switch_and_compare(make("ab", c2_initial=(30.0, 25.0)), make("ab"))
    assert first == pytest.approx(previous, rel=1e-9, abs=1e-12)


def test_ab_align_clips_to_the_gain_range_and_ignores_a_zero_regressor():
    law = make("ab", c2_initial=(5.0, 5.0), c2_max=(20.0, 20.0))
    law.align((-1e3, 1e3), xy(0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # x: needs > c2_max; y: e2 = 0
    assert law.axes[0].c2_hat == 20.0 and law.axes[1].c2_hat == 5.0


def test_rbfnnbc_align_changes_the_weights_by_the_least_norm_step():
    law = make("rbfnnbc")
    args = xy(0.2, -0.1, -0.3, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    before = make("rbfnnbc").update(args, DT)
    law.align((before[0] + 0.5, before[1] - 0.25), args)
    w = np.array(law.axes[0].weights)
    assert np.all(w < 0.0) and np.ptp(w / w[0]) < 1.0  # every weight moved, along the basis vector
    assert law.update(args, DT) == pytest.approx((before[0] + 0.5, before[1] - 0.25), rel=1e-12)


def test_array_align_matches_the_scalar_align():
    prev = (np.array([0.5, -2.0, 4.0]), np.array([0.0, 1.0, -1.0]))
    x, vx = np.array([0.1, -0.2, 0.0]), np.array([0.3, 0.0, -0.1])
    for name in NAMES:
        batch = make(name, ARRAY)
        batch.align(prev, xy(x, vx, -x, vx, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        out = batch.update(xy(x, vx, -x, vx, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), DT)
        for m in range(3):
            scalar = make(name)
            a = xy(float(x[m]), float(vx[m]), float(-x[m]), float(vx[m]), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            scalar.align((float(prev[0][m]), float(prev[1][m])), a)
            expected = scalar.update(a, DT)
            assert (out[0][m], out[1][m]) == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name,changes,match", [
    ("ab", {"c1": (0.0, 1.0)}, "'c1': must be"),
    ("ab", {"c2_initial": (60.0, 1.0)}, "'c2_initial': must not exceed 'c2_max'"),
    ("ab", {"c1": (1.0,)}, "'c1': must have 2 elements"),
    ("ismc", {"k3": (8.0, 0.0)}, "'k3': must be"),
    ("pid", {"velocity_derivative_gain": (0.2, 1.5)}, "'velocity_derivative_gain': must be"),
])
def test_gains_outside_their_rules_are_refused(name, changes, match):
    with pytest.raises(ValueError, match=match):
        make(name, **changes)


def shipped_values():
    from quad_bringup.graph_config import load_run_config

    return load_run_config("paper").node("position_controller")


def test_every_law_is_registered_and_the_proposed_law_stays_the_default():
    values = shipped_values()
    assert set(POSITION_LAWS.names) == set(NAMES)
    assert values["controller"] == "rbfnnbc"
    laws = POSITION_LAWS.build_all(values)
    assert isinstance(laws["ab"], PositionAB) and isinstance(laws["ismc"], PositionISMC)
    assert isinstance(laws["pid"], PositionPID)
    for law in laws.values():
        law.align((0.0, 0.0), xy(*(0.0,) * 10))


@pytest.mark.parametrize("param,value,rule", [
    ("ab.c2_initial", [1e3, 1.0], "'ab.c2_initial': must not exceed 'c2_max'"),
    ("ab.c1", [1.0], "must have 2 elements"),
    ("ismc.boundary_layer", 0.0, r"in \[1e-12, 1e\+06\]"),
    ("pid.velocity_derivative_gain", [0.2, 1.0], r"in \[0.0, 1.0\)"),
])
def test_the_schema_refuses_values_outside_their_rules(param, value, rule):
    values = dict(shipped_values())
    values[param] = value
    with pytest.raises(ParameterError, match=rule):
        POSITION_SCHEMA.validate(values, allow_unknown=values.keys())


class _TiltLimited:
    """A position law whose output the vehicle can only deliver up to g tan(0.6) per axis (the mapping's
    tilt limit), as the plant would."""

    LIMIT = 9.81 * math.tan(0.6)

    def __init__(self, law):
        self.law = law

    def update(self, args, dt):
        return tuple(max(-self.LIMIT, min(self.LIMIT, v)) for v in self.law.update(args, dt))


def _overshoot_after_a_large_offset(**changes):
    """Start 0.6 m from a fixed reference, no disturbance, tilt-limited: how far past the reference x goes."""
    loop = Loop(_TiltLimited(make("rbfnnbc", **changes)), start=(0.6, 0.0), disturbance=lambda t: 0.0,
                reference=lambda t: ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))).run(4.0)
    return -min(ex for _, ex, _ in loop.errors), loop


def test_rbfnnbc_bounded_approach_does_not_overshoot_a_large_offset_the_printed_law_does():
    printed, _ = _overshoot_after_a_large_offset(approach_acceleration=0.0)
    bounded, loop = _overshoot_after_a_large_offset()  # the default, 2 m/s^2
    assert printed > 0.05  # measured 0.110 m (the bounded approach: 0.0033 m; 0.0051 m with 3 m/s^2)
    assert bounded < 0.2 * printed
    assert loop.late_max(3.0) < 5e-3  # and it still arrives


def test_rbfnnbc_bounded_approach_leaves_small_errors_to_the_printed_law_bit_for_bit():
    # Within |e| <= a / Lambda^2 (3.1 cm for the defaults) the virtual control is Lambda e exactly.
    for e, e_dot in ((0.03, -0.3), (-0.0312, 0.2), (0.0, 0.0)):
        args = xy(e, e_dot, -e, e_dot, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        assert make("rbfnnbc").update(args, DT) == make("rbfnnbc", approach_acceleration=0.0).update(args, DT)
    far = xy(0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert make("rbfnnbc").update(far, DT)[0] > make("rbfnnbc", approach_acceleration=0.0).update(far, DT)[0]


def _filtered_positions(positions, velocity, **changes):
    axis = make("rbfnnbc", **changes).axes[0]
    return [axis.position(AxisInputs(x, velocity, 0.0, 0.0, 0.0), DT) for x in positions]


def test_rbfnnbc_position_filter_follows_consistent_motion_and_cuts_white_noise():
    # Constant velocity, measured exactly: the prediction is exact, so the filter returns the measurement.
    moving = [0.3 + 0.5 * DT * k for k in range(300)]
    assert _filtered_positions(moving, 0.5) == pytest.approx(moving, abs=1e-12)
    # At rest, 2 mm of white position noise: the filtered position's scatter is sqrt(k / (2 - k)) = 0.22 of it.
    noise = np.random.default_rng(1).normal(0.0, 0.002, 2000)
    filtered = np.array(_filtered_positions(list(noise), 0.0))
    assert np.std(filtered[100:]) < 0.3 * np.std(noise)
    assert _filtered_positions(list(noise), 0.0, position_filter=0.0) == list(noise)  # 0: as printed


def test_rbfnnbc_align_restarts_the_position_filter_on_the_measurement():
    law = make("rbfnnbc")
    law.update(xy(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), DT)
    jumped = xy(0.2, 0.0, -0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    law.align((1.0, -2.0), jumped)
    assert law.update(jumped, DT) == pytest.approx((1.0, -2.0), abs=1e-12)  # bumpless: e from the measurement
