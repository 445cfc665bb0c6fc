"""Parameters of the attitude controller node: the NFTSMC law (prefix ``nftsmc.``), the baselines of
quad_attitude_ctrl.baselines (``abftsmc.``, ``bsmc.``, ``pid.``), the thrust and desired-angle mapping
(``mapping.``), the command filter (``command_filter.``) and the control allocation (``allocation``).
Per-axis gains are (phi, theta, psi) triples."""

from quad_attitude_ctrl.allocation import ALLOCATIONS, RotorAllocator
from quad_attitude_ctrl.baselines import (
    ABFTSMCGains,
    AttitudeABFTSMC,
    AttitudeBSMC,
    AttitudePID,
    AttitudePIDGains,
    BSMCGains,
)
from quad_attitude_ctrl.command_filter import CommandFilterGains
from quad_attitude_ctrl.inner_loop import InnerLoop
from quad_attitude_ctrl.mapping import MappingLimits
from quad_attitude_ctrl.nftsmc import COMPENSATIONS, AttitudeNFTSMC, NFTSMCGains
from quad_common.laws import LawRegistry, LawSpec
from quad_common.mathops import SCALAR
from quad_common.model import coefficients
from quad_common.params import Param, ParamSchema, build, exponent_rule
from quad_common.shared_params import model_from_params, timing_from_params

P = "nftsmc"
NFTSMC_SCHEMA = ParamSchema(
    (
        Param(f"{P}.rho", list, "rho (phi, theta, psi), Table 1", low=0.0, low_open=True, length=3),
        Param(f"{P}.lam", list, "Lambda (phi, theta, psi), Table 1", low=0.0, low_open=True, length=3),
        Param(f"{P}.exponent_q", float, "q of eq (43): q > r (at most 10: |e|^q of an angle error stays finite)",
              low=0.0, high=10.0, low_open=True),
        Param(f"{P}.exponent_r", float, "r of eq (43): 1 < r < 2", low=1.0, high=2.0, low_open=True,
              high_open=True),
        Param(f"{P}.reaching_gain", list, "K of eq (47)", low=0.0, low_open=True, length=3),
        Param(f"{P}.terminal_gain", list, "Upsilon of eq (47)", low=0.0, length=3),
        Param(f"{P}.compensation", str, "observer compensation: corrected (one -mu1) or printed (cancels)",
              choices=COMPENSATIONS),
        Param(f"{P}.singular_term_epsilon", float, "0 drops (45)'s singular term; > 0 regularises it",
              low=0.0),
    ),
    (exponent_rule(P, lambda q, r: 1.0 < r < 2.0 and q > r, "NFTSM needs 1 < r < 2 and q > r"),),
)

MAPPING_SCHEMA = ParamSchema(
    (
        Param("mapping.vz_min", float, "lower clip of Vz [m/s^2] (must exceed -g)"),
        Param("mapping.vz_max", float, "upper clip of Vz [m/s^2]"),
        Param("mapping.max_tilt", float, "tilt limit of the desired attitude [rad]", low=0.0, high=1.5,
              low_open=True),
        Param("command_filter.natural_frequency", float, "w_n of the desired-angle filter [rad/s]", low=0.0,
              low_open=True),
        Param("command_filter.damping", float, "zeta of the desired-angle filter", low=0.0, low_open=True),
        Param("use_observer", bool, "compensate the observer's disturbance estimate"),
        Param("allocation", str, "control allocation: prioritized (the command is kept within the rotor limits, "
              "yaw given up first, then thrust; the laws' anti-windup sees what was not delivered) or none "
              "(the paper's: the plant clips each rotor, no law knows)", choices=ALLOCATIONS),
    ),
    (
        lambda v: None if v["mapping.vz_min"] > -v["model.gravity"] else
        ("mapping.vz_min", f"must exceed -g = {-v['model.gravity']!r} so that Vz + g > 0 (eqs 10-11)"),
        lambda v: None if v["mapping.vz_max"] > v["mapping.vz_min"] else
        ("mapping.vz_max", "must exceed mapping.vz_min"),
    ),
)

def _build_nftsmc(values, ops):
    return AttitudeNFTSMC(build(NFTSMCGains, values, P), coefficients(model_from_params(values)), ops)



def _gains(name, doc, low=0.0, low_open=False, **kw):
    return Param(name, list, doc + " (phi, theta, psi)", low=low, low_open=low_open, length=3, **kw)


def triple_at_most(small: str, large: str):
    """Cross check on two triples: ``small[i] <= large[i]``."""
    def check(v):
        if any(a > b for a, b in zip(v[small], v[large])):
            return small, f"must not exceed '{large}' element by element ({v[small]!r} > {v[large]!r})"
        return None
    return check


def _ratio_rule(v):
    p, q = v["abftsmc.exponent_p"], v["abftsmc.exponent_q"]
    if not 0.0 < p / q < 1.0:
        return "abftsmc.exponent_p", f"ABFTSMC needs 0 < p/q < 1 (p={p!r}, q={q!r})"
    return None


ABFTSMC_SCHEMA = ParamSchema(
    (
        _gains("abftsmc.alpha", "linear surface gain alpha of s = e' + alpha e + beta Phi(e)", low_open=True),
        _gains("abftsmc.beta", "terminal surface gain beta"),
        Param("abftsmc.exponent_p", float, "p of the fractional power p/q (0 < p/q < 1)", low=0.0, low_open=True),
        Param("abftsmc.exponent_q", float, "q of the fractional power p/q", low=0.0, low_open=True),
        Param("abftsmc.linear_zone", float, "mu: Phi(e) = e for |e| <= mu (no singular power near 0) [rad]",
              low=0.0, low_open=True),
        _gains("abftsmc.adaptation_rate", "gamma_eta of khat' = gamma_eta |s|"),
        _gains("abftsmc.initial_gain", "khat(0), start of the adaptive switching gain [rad/s^2]"),
        _gains("abftsmc.gain_limit", "upper bound of khat (it only grows) [rad/s^2]"),
    ),
    (_ratio_rule, triple_at_most("abftsmc.initial_gain", "abftsmc.gain_limit")),
)

BSMC_SCHEMA = ParamSchema(
    (
        _gains("bsmc.c1", "c1 of s = e' + c1 e [1/s]", low_open=True),
        _gains("bsmc.k", "k: linear reaching gain on s [1/s]"),
        _gains("bsmc.eta_s", "eta_s: switching gain on sat(s/phi) [rad/s^2]"),
        Param("bsmc.boundary_layer", float, "phi of sat(s/phi) [rad/s]", low=0.0, low_open=True),
    ),
)

PID_SCHEMA = ParamSchema(
    (
        _gains("pid.angle_gain", "angle P -> rate setpoint [1/s]", low_open=True),
        _gains("pid.rate_gain", "rate P -> angular acceleration [1/s]", low_open=True),
        _gains("pid.rate_integral_gain", "rate I [1/s^2]"),
        _gains("pid.rate_derivative_gain", "rate D on the measured rate [-]; < 1 for the sampled loop's "
               "stability", high=1.0, high_open=True),
        _gains("pid.integral_limit", "clamp of the I term [rad/s^2] (anti-windup)"),
    ),
)


def _coefficients(values):
    return coefficients(model_from_params(values))


ATTITUDE_LAWS = LawRegistry("attitude", (
    LawSpec(P, "backstepping nonsingular fast terminal SMC with observer compensation (proposed, eqs 42-47)",
            NFTSMC_SCHEMA, _build_nftsmc),
    LawSpec("abftsmc", "adaptive backstepping fast terminal SMC after [40] (baseline, no observer)",
            ABFTSMC_SCHEMA,
            lambda values, ops: AttitudeABFTSMC(build(ABFTSMCGains, values, "abftsmc"), _coefficients(values), ops)),
    LawSpec("bsmc", "backstepping SMC after [45] (baseline, no observer)", BSMC_SCHEMA,
            lambda values, ops: AttitudeBSMC(build(BSMCGains, values, "bsmc"), _coefficients(values), ops)),
    LawSpec("pid", "angle P / rate PID, PX4 style (baseline, no observer)", PID_SCHEMA,
            lambda values, ops: AttitudePID(build(AttitudePIDGains, values, "pid"), _coefficients(values), ops)),
))
ATTITUDE_SCHEMA = ATTITUDE_LAWS.schema + MAPPING_SCHEMA


def attitude_law_from_params(values, ops=SCALAR, name=None):
    """The node's active (or named) attitude law (the part of the inner loop that can be swapped)."""
    return ATTITUDE_LAWS.build(values, ops, name)


def inner_loop_from_params(values, ops=SCALAR) -> InnerLoop:
    """The inner loop (mapping, command filter, NFTSMC) from the node's validated parameters."""
    model = model_from_params(values)
    law = attitude_law_from_params(values, ops)
    limits = build(MappingLimits, values, "mapping")
    filter_gains = build(CommandFilterGains, values, "command_filter")
    allocator = RotorAllocator(model, ops) if values["allocation"] == "prioritized" else None
    return InnerLoop(model, limits, filter_gains, law, timing_from_params(values).dt, ops,
                     use_observer=values["use_observer"], allocator=allocator)
