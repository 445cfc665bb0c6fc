"""Parameters of the position controller node: ``controller``, ``schedule`` and one namespace per law
(``rbfnnbc.``, the proposed law; ``ab.``, ``ismc.``, ``pid.``, the baselines of
quad_position_ctrl.baselines; and any law a plugin adds), generated from each law's gains dataclass
(quad_common.gains). Every gain of the project's laws is an (x, y) pair. The laws are those of the
entry-point group ``quad.laws.position`` (quad_common.law_plugins), found on first use."""

from quad_common.laws import LawRegistry
from quad_common.params import ParamSchema

POSITION_LAWS = LawRegistry("position")


def position_schema() -> ParamSchema:
    return POSITION_LAWS.schema


def __getattr__(name):
    """``POSITION_SCHEMA`` (the name other modules import), built on first use from the installed laws."""
    if name == "POSITION_SCHEMA":
        return position_schema()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
