"""Parameters of the altitude controller node: ``controller``, ``schedule`` and one namespace per law
(``adiftsmc.``, the proposed law; ``ab.``, ``ismc.``, ``pid.``, the baselines of
quad_altitude_ctrl.baselines), generated from each law's gains dataclass (quad_common.gains)."""

from quad_altitude_ctrl import adiftsmc, baselines
from quad_common.laws import LawRegistry

ALTITUDE_LAWS = LawRegistry("altitude", (adiftsmc.LAW, baselines.AB, baselines.ISMC, baselines.PID))
ALTITUDE_SCHEMA = ALTITUDE_LAWS.schema
