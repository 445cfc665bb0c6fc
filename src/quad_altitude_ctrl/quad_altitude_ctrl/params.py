"""Parameters of the altitude controller node: one namespace per law (``adiftsmc.``, the proposed law;
``ab.``, ``ismc.``, ``pid.``, the baselines of quad_altitude_ctrl.baselines)."""

from quad_altitude_ctrl.adiftsmc import SURFACE_READINGS, ADIFTSMCGains, AltitudeADIFTSMC
from quad_altitude_ctrl.baselines import (
    AltitudeAB,
    AltitudeABGains,
    AltitudeISMC,
    AltitudeISMCGains,
    AltitudePID,
    AltitudePIDGains,
)
from quad_common.laws import LawRegistry, LawSpec
from quad_common.mathops import SCALAR
from quad_common.model import coefficients
from quad_common.params import Param, ParamSchema, build, exponent_rule
from quad_common.shared_params import model_from_params

P = "adiftsmc"
ADIFTSMC_SCHEMA = ParamSchema(
    (
        Param(f"{P}.lambda_z", float, "surface gain lambda_z (Table 1)", low=0.0, low_open=True),
        Param(f"{P}.beta_z", float, "terminal gain beta_z (Table 1)", low=0.0, low_open=True),
        Param(f"{P}.exponent_q", float, "numerator q of the fractional power q/r (0 < q < r)", low=0.0, low_open=True),
        Param(f"{P}.exponent_r", float, "denominator r of the fractional power q/r", low=0.0, low_open=True),
        Param(f"{P}.adaptation_rates", list, "gamma_0, gamma_1, gamma_2 of eq (17) (Table 1)", low=0.0,
              length=3),
        Param(f"{P}.leakage", float, "leakage tau of eq (17)", low=0.0),
        Param(f"{P}.gain_limits", list, "upper bounds of the adaptive gains (projection)", low=0.0, length=3),
        Param(f"{P}.initial_gains", list, "initial adaptive gains a_i(0)", low=0.0, length=3),
        Param(f"{P}.boundary_layer", float, "boundary layer phi of sat(S/phi); 0 = pure sign", low=0.0),
        Param(f"{P}.surface_reading", str, "eq (12) reading: corrected (damped) or printed (undamped)",
              choices=SURFACE_READINGS),
    ),
    (exponent_rule(P, lambda q, r: 0.0 < q < r, "ADIFTSMC needs 0 < q < r"),),
)


def _build_adiftsmc(values, ops):
    b3 = coefficients(model_from_params(values)).b3
    return AltitudeADIFTSMC(build(ADIFTSMCGains, values, P), b3, ops)


def at_most(small: str, large: str):
    """Cross check: ``small <= large``."""
    def check(v):
        if not v[small] <= v[large]:
            return small, f"must not exceed '{large}' ({v[small]!r} > {v[large]!r})"
        return None
    return check


AB_SCHEMA = ParamSchema(
    (
        Param("ab.c1", float, "backstepping gain c1 [1/s] of alpha1 = z_d' - c1 e1", low=0.0, low_open=True),
        Param("ab.adaptation_rate", float, "gamma of c2hat' = gamma e2^2", low=0.0),
        Param("ab.c2_initial", float, "c2hat(0), start of the adaptive damping gain", low=0.0),
        Param("ab.c2_max", float, "upper bound of c2hat (it only grows)", low=0.0),
    ),
    (at_most("ab.c2_initial", "ab.c2_max"),),
)

ISMC_SCHEMA = ParamSchema(
    (
        Param("ismc.k1", float, "k1 of s = e' + k1 e + k2 int(e)", low=0.0, low_open=True),
        Param("ismc.k2", float, "k2 of s (integral gain)", low=0.0, low_open=True),
        Param("ismc.k3", float, "k3: linear reaching gain on s", low=0.0, low_open=True),
        Param("ismc.k4", float, "k4: switching gain on sat(s/phi)", low=0.0),
        Param("ismc.boundary_layer", float, "phi of sat(s/phi) [m/s]", low=0.0, low_open=True),
    ),
)

PID_SCHEMA = ParamSchema(
    (
        Param("pid.position_gain", float, "position P -> velocity setpoint [1/s]", low=0.0, low_open=True),
        Param("pid.velocity_gain", float, "velocity P -> acceleration [1/s]", low=0.0, low_open=True),
        Param("pid.velocity_integral_gain", float, "velocity I [1/s^2]", low=0.0),
        Param("pid.velocity_derivative_gain", float, "velocity D on the measured velocity [-]; < 1 for the "
              "sampled loop's stability", low=0.0, high=1.0, high_open=True),
        Param("pid.integral_limit", float, "clamp of the I term [m/s^2] (anti-windup)", low=0.0),
    ),
)


def _b3(values):
    return coefficients(model_from_params(values)).b3


ALTITUDE_LAWS = LawRegistry("altitude", (
    LawSpec(P, "adaptive double-loop integral fast terminal SMC (proposed, eqs 12-17)", ADIFTSMC_SCHEMA,
            _build_adiftsmc),
    LawSpec("ab", "adaptive backstepping after [40] (baseline)", AB_SCHEMA,
            lambda values, ops: AltitudeAB(build(AltitudeABGains, values, "ab"), _b3(values), ops)),
    LawSpec("ismc", "integral sliding mode after [45] (baseline)", ISMC_SCHEMA,
            lambda values, ops: AltitudeISMC(build(AltitudeISMCGains, values, "ismc"), _b3(values), ops)),
    LawSpec("pid", "cascaded position P / velocity PID, PX4 style (baseline)", PID_SCHEMA,
            lambda values, ops: AltitudePID(build(AltitudePIDGains, values, "pid"), ops)),
))
ALTITUDE_SCHEMA = ALTITUDE_LAWS.schema


def altitude_law_from_params(values, ops=SCALAR, name=None):
    """The node's active (or named) altitude law from its validated parameters (shared model included)."""
    return ALTITUDE_LAWS.build(values, ops, name)
