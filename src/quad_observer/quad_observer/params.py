"""Parameters of the disturbance observer node (prefix ``fdo.``)."""

from quad_common.mathops import SCALAR
from quad_common.model import coefficients
from quad_common.params import Param, ParamSchema, build
from quad_common.shared_params import model_from_params
from quad_observer.fdo import GAIN_ORDERS, FiniteTimeObserver, ObserverGains

P = "fdo"
TORQUE_SOURCES = ("command", "telemetry")
FDO_SCHEMA = ParamSchema(
    (
        Param("torque_source", str, "the torques eq (39) propagates with: command (the wrench held over the "
              "interval, as the paper's g u) or telemetry (the torques of the rotor speeds the plant reports "
              "at the interval's end: what the rotors applied; needed with motor lag)", choices=TORQUE_SOURCES),
        Param(f"{P}.table_gains", list, "(h1, h2, h3) as printed in Table 1", low=0.0, low_open=True, length=3),
        Param(f"{P}.lipschitz", float, "R (Table 1's L): bound on the disturbance's second derivative",
              low=0.0, low_open=True),
        Param(f"{P}.gain_order", str, "corrected (h3, h2, h1 on the 2/3, 1/2, sign terms) or printed",
              choices=GAIN_ORDERS),
    )
)


def observer_from_params(values, ops=SCALAR):
    coeffs = coefficients(model_from_params(values))
    return FiniteTimeObserver(build(ObserverGains, values, P), coeffs, ops)
