"""Parameters of the position controller node (prefix ``rbfnnbc.``)."""

from quad_common.laws import LawRegistry, LawSpec
from quad_common.mathops import SCALAR
from quad_common.params import Param, ParamSchema, build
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


POSITION_LAWS = LawRegistry("position", (
    LawSpec(P, "RBF neural-network backstepping (proposed, eqs 26-34)", RBFNNBC_SCHEMA,
            lambda values, ops: PositionRBFNNBC(build(RBFNNBCGains, values, P), ops)),
))
POSITION_SCHEMA = POSITION_LAWS.schema


def position_law_from_params(values, ops=SCALAR, name=None):
    """The node's active (or named) horizontal position law."""
    return POSITION_LAWS.build(values, ops, name)
