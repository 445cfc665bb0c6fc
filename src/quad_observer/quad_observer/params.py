"""Parameters of the disturbance observer node: ``torque_source`` and the gains (prefix ``fdo.``, generated
from quad_observer.fdo.ObserverGains, quad_common.gains)."""

from quad_common.gains import gains_schema
from quad_common.mathops import SCALAR
from quad_common.model import coefficients
from quad_common.params import Param, ParamSchema, build
from quad_common.shared_params import model_from_params
from quad_observer.fdo import FiniteTimeObserver, ObserverGains

P = "fdo"
TORQUE_SOURCES = ("command", "telemetry")
FDO_SCHEMA = ParamSchema(
    (
        Param("torque_source", str, "the torques eq (39) propagates with: command (the wrench held over the "
              "interval, as the paper's g u) or telemetry (the torques of the rotor speeds the plant reports "
              "at the interval's end: what the rotors applied; needed with motor lag)", choices=TORQUE_SOURCES),
    )
) + gains_schema(ObserverGains, P)


def observer_from_params(values, ops=SCALAR):
    coeffs = coefficients(model_from_params(values))
    return FiniteTimeObserver(build(ObserverGains, values, P), coeffs, ops)
