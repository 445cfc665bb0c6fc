"""Parameters of the position controller node: one namespace per law (``rbfnnbc.``, the proposed law;
``ab.``, ``ismc.``, ``pid.``, the baselines of quad_position_ctrl.baselines). Every gain is an (x, y) pair."""

from quad_common.laws import LawRegistry, LawSpec
from quad_common.mathops import SCALAR
from quad_common.model import coefficients
from quad_common.params import Param, ParamSchema, build
from quad_common.shared_params import model_from_params
from quad_position_ctrl.baselines import (
    PositionAB,
    PositionABGains,
    PositionISMC,
    PositionISMCGains,
    PositionPID,
    PositionPIDGains,
)
from quad_position_ctrl.rbfnnbc import PositionRBFNNBC, RBFNNBCGains

P = "rbfnnbc"
RBFNNBC_SCHEMA = ParamSchema(
    (
        Param(f"{P}.virtual_gain", list, "Lambda_chi (x, y), Table 1", low=0.0, low_open=True, length=2),
        Param(f"{P}.error_gain", list, "K (x, y), Table 1", low=0.0, low_open=True, length=2),
        Param(f"{P}.learning_rate", list, "gamma (x, y) of eq (34), Table 1", low=0.0, length=2),
        Param(f"{P}.leakage", float, "leakage tau of eq (34)", low=0.0),
        Param(f"{P}.centres", list, "RBF centres c_j (Table 1)"),
        Param(f"{P}.width", float, "RBF width b (Table 1)", low=0.0, low_open=True),
    ),
    (lambda v: None if v[f"{P}.centres"] else (f"{P}.centres", "needs at least one centre"),),
)



def pairwise_at_most(small: str, large: str):
    """Cross check on two (x, y) lists: ``small[i] <= large[i]``."""
    def check(v):
        if any(a > b for a, b in zip(v[small], v[large])):
            return small, f"must not exceed '{large}' element by element ({v[small]!r} > {v[large]!r})"
        return None
    return check


def _gains(name, doc, low=0.0, low_open=False, **kw):
    return Param(name, list, doc + " (x, y)", low=low, low_open=low_open, length=2, **kw)


AB_SCHEMA = ParamSchema(
    (
        _gains("ab.c1", "backstepping gain c1 [1/s] of alpha1 = chi_d' - c1 e1", low_open=True),
        _gains("ab.adaptation_rate", "gamma of c2hat' = gamma e2^2"),
        _gains("ab.c2_initial", "c2hat(0), start of the adaptive damping gain"),
        _gains("ab.c2_max", "upper bound of c2hat (it only grows)"),
    ),
    (pairwise_at_most("ab.c2_initial", "ab.c2_max"),),
)

ISMC_SCHEMA = ParamSchema(
    (
        _gains("ismc.k1", "k1 of s = e' + k1 e + k2 int(e)", low_open=True),
        _gains("ismc.k2", "k2 of s (integral gain)", low_open=True),
        _gains("ismc.k3", "k3: linear reaching gain on s", low_open=True),
        _gains("ismc.k4", "k4: switching gain on sat(s/phi)"),
        Param("ismc.boundary_layer", float, "phi of sat(s/phi) [m/s]", low=0.0, low_open=True),
    ),
)

PID_SCHEMA = ParamSchema(
    (
        _gains("pid.position_gain", "position P -> velocity setpoint [1/s]", low_open=True),
        _gains("pid.velocity_gain", "velocity P -> acceleration [1/s]", low_open=True),
        _gains("pid.velocity_integral_gain", "velocity I [1/s^2]"),
        _gains("pid.velocity_derivative_gain", "velocity D on the measured velocity [-]; < 1 for the sampled "
               "loop's stability", high=1.0, high_open=True),
        _gains("pid.integral_limit", "clamp of the I term [m/s^2] (anti-windup)"),
    ),
)


def _drag(values):
    c = coefficients(model_from_params(values))
    return c.b1, c.b2


POSITION_LAWS = LawRegistry("position", (
    LawSpec(P, "RBF neural-network backstepping (proposed, eqs 26-34)", RBFNNBC_SCHEMA,
            lambda values, ops: PositionRBFNNBC(build(RBFNNBCGains, values, P), ops)),
    LawSpec("ab", "adaptive backstepping after [40] (baseline)", AB_SCHEMA,
            lambda values, ops: PositionAB(build(PositionABGains, values, "ab"), _drag(values), ops)),
    LawSpec("ismc", "integral sliding mode after [45] (baseline)", ISMC_SCHEMA,
            lambda values, ops: PositionISMC(build(PositionISMCGains, values, "ismc"), _drag(values), ops)),
    LawSpec("pid", "cascaded position P / velocity PID, PX4 style (baseline)", PID_SCHEMA,
            lambda values, ops: PositionPID(build(PositionPIDGains, values, "pid"), ops)),
))
POSITION_SCHEMA = POSITION_LAWS.schema


def position_law_from_params(values, ops=SCALAR, name=None):
    """The node's active (or named) horizontal position law."""
    return POSITION_LAWS.build(values, ops, name)
