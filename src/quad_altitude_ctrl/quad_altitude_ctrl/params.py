"""Parameters of the altitude controller node: ``controller``, ``schedule`` and one namespace per law
(``adiftsmc.``, the proposed law; ``ab.``, ``ismc.``, ``pid.``, the baselines of
quad_altitude_ctrl.baselines; and any law a plugin adds), generated from each law's gains dataclass
(quad_common.gains). The laws are those of the entry-point group ``quad.laws.altitude``
(quad_common.law_plugins), found on first use."""

from quad_common.laws import LawRegistry
from quad_common.params import ParamSchema

ALTITUDE_LAWS = LawRegistry("altitude")


def altitude_schema() -> ParamSchema:
    return ALTITUDE_LAWS.schema


def __getattr__(name):
    """``ALTITUDE_SCHEMA`` (the name other modules import), built on first use from the installed laws."""
    if name == "ALTITUDE_SCHEMA":
        return altitude_schema()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
