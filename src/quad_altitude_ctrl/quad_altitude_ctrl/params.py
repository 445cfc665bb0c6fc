"""Parameters of the altitude controller node (prefix ``adiftsmc.``: one namespace per law)."""

from quad_altitude_ctrl.adiftsmc import SURFACE_READINGS, ADIFTSMCGains, AltitudeADIFTSMC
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


ALTITUDE_LAWS = LawRegistry("altitude", (
    LawSpec(P, "adaptive double-loop integral fast terminal SMC (proposed, eqs 12-17)", ADIFTSMC_SCHEMA,
            _build_adiftsmc),
))
ALTITUDE_SCHEMA = ALTITUDE_LAWS.schema


def altitude_law_from_params(values, ops=SCALAR, name=None):
    """The node's active (or named) altitude law from its validated parameters (shared model included)."""
    return ALTITUDE_LAWS.build(values, ops, name)
