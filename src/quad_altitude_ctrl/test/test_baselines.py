"""The baseline altitude laws (AB after [40], ISMC after [45], PX4-style PID) and the bumpless align() of
every altitude law, the proposed ADIFTSMC included."""

import math

import numpy as np
import pytest

from quad_altitude_ctrl.adiftsmc import ADIFTSMCGains, AltitudeADIFTSMC
from quad_altitude_ctrl.baselines import (
    AltitudeAB,
    AltitudeABGains,
    AltitudeISMC,
    AltitudeISMCGains,
    AltitudePID,
    AltitudePIDGains,
)
from quad_altitude_ctrl.params import ALTITUDE_LAWS, ALTITUDE_SCHEMA
from quad_common.law_api import AltitudeInputs, AxisInputs
from quad_common.mathops import ARRAY, SCALAR
from quad_common.model import QuadrotorParams, coefficients
from quad_common.params import ParameterError

B3 = coefficients(QuadrotorParams()).b3
DT = 0.01


# The sourced start values before tuning (docs/tuning.md; the shipped defaults are the tuned ones): the
# figures below were measured with them.
START = {"ab": {"c1": 3.227, "c2_initial": 10.0}, "ismc": {"k1": 4.0},
         "pid": {"position_gain": 1.0, "velocity_gain": 4.0, "velocity_integral_gain": 2.0}, "adiftsmc": {}}


def make(name, ops=SCALAR, **changes):
    changes = {**START[name], **changes}
    if name == "ab":
        return AltitudeAB(AltitudeABGains(**changes), B3, ops)
    if name == "ismc":
        return AltitudeISMC(AltitudeISMCGains(**changes), B3, ops)
    if name == "pid":
        return AltitudePID(AltitudePIDGains(**changes), ops)
    if name == "adiftsmc":
        return AltitudeADIFTSMC(ADIFTSMCGains(**changes), B3, ops)
    raise KeyError(name)


def z_inputs(*values):
    """AltitudeInputs from (z, z', z_d, z_d', z_d'')."""
    return AltitudeInputs(AxisInputs(*values))


def paper_reference(t):
    return math.sin(t), math.cos(t), -math.sin(t)


def paper_disturbance(t):
    return 2.0 * math.sin(0.8 * t)


class Loop:
    """z'' = b3 z' + Vz + D (eq 3), Vz held over DT (10 Euler substeps)."""

    def __init__(self, law, z0=0.001, reference=paper_reference, disturbance=paper_disturbance):
        self.law, self.z, self.zd, self.t = law, z0, 0.0, 0.0
        self.reference, self.disturbance = reference, disturbance
        self.errors, self.last_output = [], None

    def args(self):
        return z_inputs(self.z, self.zd, *self.reference(self.t))

    def step(self, law=None):
        law = self.law if law is None else law
        args = self.args()
        vz = law.update(args, DT)
        self.errors.append((self.t, self.z - args.z.reference))
        h = DT / 10
        for j in range(10):
            self.zd += h * (B3 * self.zd + vz + self.disturbance(self.t + j * h))
            self.z += h * self.zd
        self.t += DT
        self.last_output = vz
        return vz

    def run(self, duration):
        for _ in range(int(round(duration / DT))):
            self.step()
        return self

    def late_max(self, after):
        return max(abs(e) for t, e in self.errors if t >= after)


# With the start values (START): measured 0.058, 0.006, 0.38 m.
# The PX4 default gains are soft (position P = 1/s), hence PID's large tracking error on z_d = sin t.
@pytest.mark.parametrize("name,bound", [("ab", 0.07), ("ismc", 0.01), ("pid", 0.45)])
def test_each_baseline_tracks_sin_t_under_the_paper_disturbance(name, bound):
    loop = Loop(make(name)).run(15.0)
    assert loop.late_max(5.0) < bound
    assert loop.late_max(10.0) < bound  # not growing


@pytest.mark.parametrize("name", ["ab", "ismc", "pid"])
def test_each_baseline_regulates_a_step_without_disturbance(name):
    loop = Loop(make(name), z0=0.5, reference=lambda t: (0.0, 0.0, 0.0), disturbance=lambda t: 0.0).run(10.0)
    assert loop.late_max(8.0) < 2e-3


def test_ab_adaptive_gain_starts_at_its_start_value_grows_and_stays_bounded():
    law = make("ab", adaptation_rate=50.0, c2_max=12.0)
    assert law.c2_hat == 10.0
    Loop(law, z0=2.0).run(5.0)
    assert law.c2_hat == pytest.approx(12.0)


def test_pid_integrator_is_clamped():
    law = make("pid", velocity_integral_gain=100.0, integral_limit=0.5)
    for _ in range(100):
        law.update(z_inputs(-1.0, 0.0, 0.0, 0.0, 0.0), DT)  # a persistent error
    assert law.integral == pytest.approx(0.5)


@pytest.mark.parametrize("name", ["ab", "ismc", "pid", "adiftsmc"])
def test_scalar_and_array_backends_agree_on_a_batch_of_three(name):
    starts = (0.001, 0.3, -0.7)
    scalars = [Loop(make(name), z0=z0) for z0 in starts]
    batch = make(name, ARRAY)
    z, zd = np.array(starts), np.zeros(3)
    for k in range(300):
        t = k * DT
        outputs = [loop.step() for loop in scalars]
        vz = batch.update(z_inputs(z, zd, *paper_reference(t)), DT)
        np.testing.assert_allclose(vz, outputs, rtol=1e-12, atol=1e-12)
        # Advance the batch exactly as the scalar loops did, so the next inputs agree too.
        h = DT / 10
        for j in range(10):
            zd = zd + h * (B3 * zd + vz + paper_disturbance(t + j * h))
            z = z + h * zd
    np.testing.assert_allclose(z, [loop.z for loop in scalars], rtol=1e-12, atol=1e-12)


def switch_and_compare(old, new, warmup=3.0, **loop_kw):
    """Fly ``old`` for ``warmup`` s, switch to ``new`` (aligned) at the next tick; return the old law's
    last output, the new law's first output and the loop (which then keeps flying ``new``)."""
    loop = Loop(old, **loop_kw).run(warmup)
    previous = loop.last_output
    new.align(previous, loop.args())
    first = loop.step(new)
    loop.law = new
    return previous, first, loop


# AB's only state is a bounded gain, so its exactness depends on the state: tested separately below.
@pytest.mark.parametrize("old_name,new_name", [(a, b) for a in ("ab", "ismc", "pid", "adiftsmc")
                                               for b in ("ismc", "pid", "adiftsmc") if a != b])
def test_align_makes_the_first_output_equal_the_previous_output(old_name, new_name):
    previous, first, loop = switch_and_compare(make(old_name), make(new_name))
    assert first == pytest.approx(previous, rel=1e-9, abs=1e-9)
    loop.run(10.0)
    assert loop.late_max(loop.t - 3.0) < 0.45  # and the loop stays closed after the switch


def test_without_align_the_switch_bumps():
    """The test above can fail: a fresh ISMC (integral 0) does not reproduce the previous output."""
    loop = Loop(make("pid")).run(3.0)
    assert abs(make("ismc").update(loop.args(), DT) - loop.last_output) > 0.1


def test_ab_align_seeds_its_adaptive_gain_when_the_needed_value_is_in_range():
    # A previous AB with a larger damping gain: the new AB can reproduce its output exactly.
    previous, first, _ = switch_and_compare(make("ab", c2_initial=30.0), make("ab"))
    assert first == pytest.approx(previous, rel=1e-9, abs=1e-12)


def test_ab_align_gives_the_closest_output_when_the_needed_gain_is_out_of_range():
    law = make("ab", c2_initial=5.0, c2_max=20.0)
    args = z_inputs(0.1, 0.0, 0.0, 0.0, 0.0)  # e1 = 0.1, e2 = c1 e1 > 0
    e2 = law.gains.c1 * 0.1
    rest = -law.gains.c1 * (e2 - law.gains.c1 * 0.1) - 0.1
    law.align(rest - 100.0 * e2, args)  # would need c2hat = 100 > c2_max
    assert law.c2_hat == 20.0
    law.align(rest + 1.0, args)  # would need c2hat < 0 < c2_initial
    assert law.c2_hat == 5.0
    law.align(123.0, z_inputs(0.0, 0.0, 0.0, 0.0, 0.0))  # e2 = 0: c2hat cannot matter, left alone
    assert law.c2_hat == 5.0


def test_adiftsmc_align_raises_a0_only_when_the_switching_gain_is_too_small():
    law = make("adiftsmc")
    assert law.adaptive_gains == (0.0, 0.0, 0.0)
    args = z_inputs(0.05, 0.1, 0.0, 0.0, 0.0)
    law.align(-3.0, args)
    assert law.adaptive_gains[0] > 0.0
    assert law.update(args, DT) == pytest.approx(-3.0)


def test_adiftsmc_align_with_a_pure_sign_sets_a0_to_the_needed_magnitude():
    law = make("adiftsmc", boundary_layer=0.0, initial_gains=(1.0, 0.5, 0.5))
    args = z_inputs(0.05, 0.1, 0.0, 0.0, 0.0)
    law.align(-3.0, args)
    assert law.update(args, DT) == pytest.approx(-3.0)
    too_far = make("adiftsmc", boundary_layer=0.0)
    too_far.align(1e3, args)  # would need a0 far above its bound: the closest output instead
    assert too_far.adaptive_gains[0] == too_far.gains.gain_limits[0]


def test_array_align_matches_the_scalar_align():
    prev = np.array([0.5, -2.0, 4.0])
    args = z_inputs(np.array([0.1, -0.2, 0.0]), np.array([0.3, 0.0, -0.1]), 0.0, 0.0, 0.0)
    for name in ("ab", "ismc", "pid", "adiftsmc"):
        batch = make(name, ARRAY)
        batch.align(prev, args)
        out = batch.update(args, DT)
        for m in range(3):
            scalar = make(name)
            member = z_inputs(float(args.z.position[m]), float(args.z.velocity[m]), 0.0, 0.0, 0.0)
            scalar.align(float(prev[m]), member)
            assert out[m] == pytest.approx(scalar.update(member, DT), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name,changes,match", [
    ("ab", {"c1": 0.0}, r"'c1': must be float in \[1e-12"),
    ("ab", {"c2_initial": 60.0, "c2_max": 50.0}, "'c2_initial': must not exceed 'c2_max'"),
    ("ismc", {"k2": 0.0}, "'k2': must be"),
    ("ismc", {"boundary_layer": 0.0}, "'boundary_layer': must be"),
    ("pid", {"velocity_derivative_gain": 1.0}, r"'velocity_derivative_gain': must be float in \[0.0, 1.0\)"),
    ("pid", {"position_gain": -1.0}, "'position_gain': must be"),
])
def test_gains_outside_their_rules_are_refused(name, changes, match):
    with pytest.raises(ValueError, match=match):
        make(name, **changes)


def shipped_values():
    from quad_bringup.graph_config import load_run_config

    return load_run_config("paper").node("altitude_controller")


def test_every_law_is_registered_and_the_proposed_law_stays_the_default():
    values = shipped_values()
    assert set(ALTITUDE_LAWS.names) == {"adiftsmc", "ab", "ismc", "pid"}
    assert values["controller"] == "adiftsmc"
    laws = ALTITUDE_LAWS.build_all(values)
    assert isinstance(laws["ab"], AltitudeAB) and isinstance(laws["ismc"], AltitudeISMC)
    assert isinstance(laws["pid"], AltitudePID)
    for law in laws.values():  # every law offers the bumpless-switch interface
        law.align(0.0, z_inputs(0.0, 0.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("param,value,rule", [
    ("ab.c2_initial", 1e3, "'ab.c2_initial': must not exceed 'c2_max'"),
    ("ab.c1", 0.0, r"in \[1e-12, 1e\+06\]"),
    ("ismc.k3", -1.0, r"in \[1e-12, 1e\+06\]"),
    ("pid.velocity_derivative_gain", 1.0, r"in \[0.0, 1.0\)"),
    ("controller", "lqr", "must be one of"),
])
def test_the_schema_refuses_values_outside_their_rules(param, value, rule):
    values = dict(shipped_values())
    values[param] = value
    with pytest.raises(ParameterError, match=rule):
        ALTITUDE_SCHEMA.validate(values, allow_unknown=values.keys())
