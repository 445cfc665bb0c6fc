"""The baseline attitude laws (ABFTSMC after [40], BSMC after [45], PX4-style PID) and the bumpless
align() of every attitude law, the proposed NFTSMC included."""

import math

import numpy as np
import pytest

from quad_attitude_ctrl.baselines import (
    ABFTSMCGains,
    AttitudeABFTSMC,
    AttitudeBSMC,
    AttitudePID,
    AttitudePIDGains,
    BSMCGains,
)
from quad_attitude_ctrl.nftsmc import AttitudeNFTSMC, NFTSMCGains
from quad_attitude_ctrl.params import ATTITUDE_LAWS, ATTITUDE_SCHEMA
from quad_common.law_api import AttitudeInputs
from quad_common.mathops import ARRAY, SCALAR
from quad_common.model import QuadrotorParams, coefficients, rotational_drift
from quad_common.params import ParameterError

COEFFS = coefficients(QuadrotorParams())
INPUT_GAIN = (COEFFS.a1, COEFFS.a2, COEFFS.a3)
ZERO3 = (0.0, 0.0, 0.0)
DT = 2e-3  # the inner loop's 500 Hz
NAMES = ("abftsmc", "bsmc", "pid", "nftsmc")


# The sourced start values before tuning (docs/tuning.md; the shipped defaults are the tuned ones): the
# figures below were measured with them.
START = {"abftsmc": {"alpha": (9.34,) * 3, "adaptation_rate": (17.45,) * 3, "initial_gain": (2.5,) * 3},
         "bsmc": {"c1": (10.0,) * 3, "k": (10.0,) * 3, "eta_s": (2.5,) * 3},
         "pid": {"angle_gain": (6.5, 6.5, 2.8), "rate_gain": (30.0,) * 3}, "nftsmc": {}}


def make(name, ops=SCALAR, **changes):
    changes = {**START[name], **changes}
    if name == "abftsmc":
        return AttitudeABFTSMC(ABFTSMCGains(**changes), COEFFS, ops)
    if name == "bsmc":
        return AttitudeBSMC(BSMCGains(**changes), COEFFS, ops)
    if name == "pid":
        return AttitudePID(AttitudePIDGains(**changes), COEFFS, ops)
    if name == "nftsmc":
        return AttitudeNFTSMC(NFTSMCGains(**changes), COEFFS, ops)
    raise KeyError(name)


def reference(t):
    """Small roll/pitch manoeuvres and the paper's psi_d = sin 0.8t, with exact derivatives."""
    return ((0.1 * math.sin(t), -0.1 * math.sin(t), math.sin(0.8 * t)),
            (0.1 * math.cos(t), -0.1 * math.cos(t), 0.8 * math.cos(0.8 * t)),
            (-0.1 * math.sin(t), 0.1 * math.sin(t), -0.64 * math.sin(0.8 * t)))


class Loop:
    """Eqs (4)-(6) with D = 2 sin(0.8 t) on each axis, u held over DT (4 Euler substeps); no observer."""

    def __init__(self, law, eta0=(0.2, -0.15, 0.3)):
        self.law, self.t = law, 0.0
        self.eta, self.omega = list(eta0), [0.0, 0.0, 0.0]
        self.errors, self.last_output = [], None

    def args(self):
        return (tuple(self.eta), tuple(self.omega), *reference(self.t), ZERO3, 0.0)

    def step(self, law=None):
        law = self.law if law is None else law
        args = self.args()
        u = law.update(AttitudeInputs(*args), DT)
        self.errors.append((self.t, [self.eta[i] - args[2][i] for i in range(3)]))
        h = DT / 4
        for j in range(4):
            d = 2.0 * math.sin(0.8 * (self.t + j * h))
            f = rotational_drift(COEFFS, *self.omega)
            acc = [f[i] + INPUT_GAIN[i] * u[i] + d for i in range(3)]
            self.omega = [w + h * a for w, a in zip(self.omega, acc)]
            self.eta = [e + h * w for e, w in zip(self.eta, self.omega)]
        self.t += DT
        self.last_output = u
        return u

    def run(self, duration):
        for _ in range(int(round(duration / DT))):
            self.step()
        return self

    def late_max(self, after):
        return max(max(abs(v) for v in e) for t, e in self.errors if t >= after)


# Dataclass defaults (the sourced start values, before tuning), no observer: measured 0.0105, 0.0015,
# 0.0156 rad after 5 s (NFTSMC without its observer: 0.057).
@pytest.mark.parametrize("name,bound", [("abftsmc", 0.015), ("bsmc", 3e-3), ("pid", 0.025)])
def test_each_baseline_tracks_under_the_paper_disturbance_without_an_observer(name, bound):
    loop = Loop(make(name)).run(10.0)
    assert loop.late_max(5.0) < bound
    assert loop.late_max(8.0) < bound


def test_abftsmc_adaptive_gain_grows_from_its_start_value_and_stays_bounded():
    law = make("abftsmc", gain_limit=(4.0, 4.0, 4.0))
    assert law.switching_gain == (2.5, 2.5, 2.5)
    Loop(law).run(3.0)
    assert all(2.5 < k <= 4.0 for k in law.switching_gain)


def test_pid_integrator_is_clamped():
    law = make("pid", integral_limit=(0.5, 0.5, 0.5))
    for _ in range(500):
        law.update(AttitudeInputs((0.3, -0.3, 0.3), ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), DT)
    assert law.integral == pytest.approx((-0.5, 0.5, -0.5))


@pytest.mark.parametrize("name", ["abftsmc", "bsmc", "pid"])
def test_yaw_error_is_wrapped(name):
    near = make(name).update(AttitudeInputs((0, 0, math.pi - 0.01), ZERO3, (0, 0, -math.pi + 0.01), ZERO3, ZERO3,
                                            ZERO3, 0.0), DT)
    small = make(name).update(AttitudeInputs((0, 0, -0.02), ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), DT)
    assert near[2] == pytest.approx(small[2], rel=1e-6)


def test_abftsmc_has_no_singularity_at_zero_error_or_zero_rate_error():
    cases = [(ZERO3, ZERO3), ((1e-300, -1e-300, 0.0), ZERO3), (ZERO3, (0.5, -0.5, 0.0)),
             ((0.01, -0.01, 0.01), ZERO3), ((0.3, -0.2, 1e-12), ZERO3), ((0.3, -0.2, 0.1), (0.0, 1e-300, 0.0))]
    for eta, omega in cases:
        u = make("abftsmc").update(AttitudeInputs(eta, omega, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), DT)
        assert all(math.isfinite(v) for v in u), (eta, omega, u)
    assert make("abftsmc").update(AttitudeInputs(ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), DT) == (0.0, 0.0, 0.0)
    # The array path evaluates both branches of Phi: neither may divide by zero or overflow.
    with np.errstate(all="raise"):
        eta = tuple(np.array([0.0, 1e-300, 0.01, 0.5]) for _ in range(3))
        u = make("abftsmc", ARRAY).update(AttitudeInputs(eta, tuple(np.zeros(4) for _ in range(3)), ZERO3, ZERO3,
                                                         ZERO3, ZERO3, 0.0), DT)
    assert all(np.all(np.isfinite(v)) for v in u)


def test_abftsmc_derivative_term_is_bounded_near_zero_and_matches_phi_on_each_branch():
    """Phi'(e) is 1 on the linear branch (|e| <= mu) and (p/q)|e|^{p/q-1} on the power branch, so the
    e' coefficient (alpha + beta Phi') stays bounded as e -> 0 (the notes' raw form would diverge)."""
    g = ABFTSMCGains(**START["abftsmc"])
    ratio = g.exponent_p / g.exponent_q
    # With khat = 0 (and no adaptation) the roll output is a1^-1 (-f - (alpha + beta Phi'(e)) e' - e).
    law = make("abftsmc", initial_gain=ZERO3, adaptation_rate=ZERO3)

    def coefficient(e):  # alpha + beta Phi'(e), from the law's response to a unit e' at error e
        rated = AttitudeInputs((e, 0, 0), (1.0, 0, 0), ZERO3, ZERO3, ZERO3, ZERO3, 0.0)
        with_rate = COEFFS.a1 * law.update(rated, DT)[0]
        without = COEFFS.a1 * law.update(AttitudeInputs((e, 0, 0), ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), DT)[0]
        return -(with_rate - without) - rotational_drift(COEFFS, 1.0, 0, 0)[0]

    for e in (0.0, 1e-12, 1e-6, g.linear_zone):
        assert coefficient(e) == pytest.approx(g.alpha[0] + g.beta[0])
    for e in (0.02, 0.1, 0.5):
        assert coefficient(e) == pytest.approx(g.alpha[0] + g.beta[0] * ratio * e ** (ratio - 1.0))


@pytest.mark.parametrize("name", NAMES)
def test_scalar_and_array_backends_agree_on_a_batch_of_three(name):
    starts = ((0.2, -0.15, 0.3), (0.0, 0.0, 0.0), (-0.4, 0.3, -3.0))
    scalars = [Loop(make(name), eta0=s) for s in starts]
    batch = make(name, ARRAY)
    eta = [np.array([s[i] for s in starts]) for i in range(3)]
    omega = [np.zeros(3) for _ in range(3)]
    for k in range(500):
        t = k * DT
        outputs = [loop.step() for loop in scalars]
        u = batch.update(AttitudeInputs(tuple(eta), tuple(omega), *reference(t), ZERO3, 0.0), DT)
        for i in range(3):
            np.testing.assert_allclose(u[i], [o[i] for o in outputs], rtol=1e-11, atol=1e-12)
        h = DT / 4
        for j in range(4):
            d = 2.0 * math.sin(0.8 * (t + j * h))
            f = rotational_drift(COEFFS, *omega)
            acc = [f[i] + INPUT_GAIN[i] * u[i] + d for i in range(3)]
            omega = [w + h * a for w, a in zip(omega, acc)]
            eta = [e + h * w for e, w in zip(eta, omega)]
    for i in range(3):
        np.testing.assert_allclose(eta[i], [loop.eta[i] for loop in scalars], rtol=1e-10, atol=1e-12)


def switch_and_compare(old, new, warmup=2.0):
    loop = Loop(old).run(warmup)
    previous = loop.last_output
    new.align(previous, AttitudeInputs(*loop.args()))
    first = loop.step(new)
    loop.law = new
    return previous, first, loop


@pytest.mark.parametrize("old_name", ["abftsmc", "bsmc", "nftsmc"])
def test_pid_align_makes_the_first_output_equal_the_previous_output(old_name):
    previous, first, loop = switch_and_compare(make(old_name), make("pid"))
    assert first == pytest.approx(previous, rel=1e-9, abs=1e-12)
    loop.run(5.0)
    assert loop.late_max(loop.t - 2.0) < 0.025  # the loop stays closed after the switch


def test_without_align_the_switch_bumps():
    loop = Loop(make("bsmc")).run(2.0)
    fresh = make("pid").update(AttitudeInputs(*loop.args()), DT)
    assert max(abs(a - b) for a, b in zip(fresh, loop.last_output)) > 1e-3


def test_abftsmc_align_seeds_its_adaptive_gains_when_the_needed_values_are_in_range():
    # A previous ABFTSMC whose gains adapted further: the new one reproduces its output exactly.
    previous, first, loop = switch_and_compare(make("abftsmc", initial_gain=(20.0, 15.0, 30.0)), make("abftsmc"))
    assert first == pytest.approx(previous, rel=1e-9, abs=1e-12)
    assert loop.law.switching_gain[0] > 2.5
    loop.run(3.0)
    assert loop.late_max(loop.t - 1.0) < 0.015


def test_abftsmc_align_clips_to_the_gain_range_and_ignores_a_zero_surface():
    law = make("abftsmc", initial_gain=(2.0, 2.0, 2.0), gain_limit=(10.0, 10.0, 10.0))
    args = ((0.05, 0.0, 0.0), ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 0.0)  # s > 0 on roll, s = 0 on pitch, yaw
    law.align((-1e3, 1e3, 1e3), AttitudeInputs(*args))  # roll would need khat >> 10
    assert law.switching_gain == (10.0, 2.0, 2.0)
    law.align((1e3, 0.0, 0.0), AttitudeInputs(*args))  # roll would need khat < 0
    assert law.switching_gain[0] == 2.0


@pytest.mark.parametrize("name", ["bsmc", "nftsmc"])
def test_stateless_laws_align_is_a_no_op(name):
    law = make(name)
    args = ((0.1, -0.1, 0.2), (0.3, 0.0, -0.2), ZERO3, ZERO3, ZERO3, ZERO3, 0.0)
    before = make(name).update(AttitudeInputs(*args), DT)
    law.align((5.0, 5.0, 5.0), AttitudeInputs(*args))
    assert law.update(AttitudeInputs(*args), DT) == before


def test_array_align_matches_the_scalar_align():
    prev = tuple(np.array([0.05, -0.2, 0.1]) for _ in range(3))
    eta = (np.array([0.1, -0.2, 0.0]), np.array([0.05, 0.0, -0.02]), np.array([0.3, -0.1, 0.0]))
    omega = (np.array([0.3, 0.0, -0.1]), np.zeros(3), np.array([0.1, 0.2, 0.3]))
    for name in ("abftsmc", "pid"):
        batch = make(name, ARRAY)
        batch.align(prev, AttitudeInputs(eta, omega, ZERO3, ZERO3, ZERO3, ZERO3, 0.0))
        out = batch.update(AttitudeInputs(eta, omega, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), DT)
        for m in range(3):
            scalar = make(name)
            e = tuple(float(v[m]) for v in eta)
            w = tuple(float(v[m]) for v in omega)
            scalar.align(tuple(float(v[m]) for v in prev), AttitudeInputs(e, w, ZERO3, ZERO3, ZERO3, ZERO3, 0.0))
            expected = scalar.update(AttitudeInputs(e, w, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), DT)
            assert tuple(o[m] for o in out) == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name,changes,match", [
    ("abftsmc", {"exponent_p": 1.0, "exponent_q": 1.0}, "0 < p/q < 1"),
    ("abftsmc", {"exponent_p": 3.0, "exponent_q": 2.0}, "0 < p/q < 1"),
    ("abftsmc", {"exponent_p": -0.5}, "'exponent_p': must be"),
    ("abftsmc", {"linear_zone": 0.0}, "linear_zone"),
    ("abftsmc", {"initial_gain": (60.0, 1.0, 1.0)}, "'initial_gain': must not exceed 'gain_limit'"),
    ("bsmc", {"c1": (10.0, 0.0, 10.0)}, "'c1': must be"),
    ("bsmc", {"boundary_layer": 0.0}, "'boundary_layer': must be"),
    ("pid", {"rate_derivative_gain": (0.0, 0.0, 1.0)}, "'rate_derivative_gain': must be"),
    ("pid", {"angle_gain": (1.0, 1.0)}, "'angle_gain': must have 3 elements"),
])
def test_gains_outside_their_rules_are_refused(name, changes, match):
    with pytest.raises(ValueError, match=match):
        make(name, **changes)


def shipped_values():
    from quad_bringup.graph_config import load_run_config

    return load_run_config("paper").node("attitude_controller")


def test_every_law_is_registered_and_the_proposed_law_stays_the_default():
    values = shipped_values()
    assert set(ATTITUDE_LAWS.names) == set(NAMES)
    assert values["controller"] == "nftsmc" and values["use_observer"] is True
    laws = ATTITUDE_LAWS.build_all(values)
    assert isinstance(laws["abftsmc"], AttitudeABFTSMC) and isinstance(laws["bsmc"], AttitudeBSMC)
    assert isinstance(laws["pid"], AttitudePID)
    for law in laws.values():
        law.align(ZERO3, AttitudeInputs(ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 0.0))


@pytest.mark.parametrize("param,value,rule", [
    ("abftsmc.exponent_p", 2.0, "0 < p/q < 1"),
    ("abftsmc.initial_gain", [1e3, 1.0, 1.0], "'abftsmc.initial_gain': must not exceed 'gain_limit'"),
    ("bsmc.k", [1.0, 1.0], "must have 3 elements"),
    ("pid.rate_derivative_gain", [0.0, 0.0, 1.0], r"in \[0.0, 1.0\)"),
])
def test_the_schema_refuses_values_outside_their_rules(param, value, rule):
    values = dict(shipped_values())
    values[param] = value
    with pytest.raises(ParameterError, match=rule):
        ATTITUDE_SCHEMA.validate(values, allow_unknown=values.keys())
