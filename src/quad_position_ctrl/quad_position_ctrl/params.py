"""Parameters of the position controller node: ``controller``, ``schedule`` and one namespace per law
(``rbfnnbc.``, the proposed law; ``ab.``, ``ismc.``, ``pid.``, the baselines of
quad_position_ctrl.baselines), generated from each law's gains dataclass (quad_common.gains). Every
gain is an (x, y) pair."""

from quad_common.laws import LawRegistry
from quad_position_ctrl import baselines, rbfnnbc

POSITION_LAWS = LawRegistry("position", (rbfnnbc.LAW, baselines.AB, baselines.ISMC, baselines.PID))
POSITION_SCHEMA = POSITION_LAWS.schema
