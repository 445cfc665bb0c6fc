"""The search spaces of ``quad tune`` (quad_studies.tune): per scheme, the laws' key gains as
:class:`Dim` dimensions, their ranges around the shipped values and their scale."""

from __future__ import annotations

from dataclasses import dataclass

from quad_bringup.graph_config import RunConfig

ALT, POS, ATT, FDO = "altitude_controller", "position_controller", "attitude_controller", "disturbance_observer"


class TuneError(ValueError):
    """Bad input to quad tune: one line, exit 2."""


@dataclass(frozen=True)
class Dim:
    """One search dimension: ``node.param`` (``elements`` of a list parameter share the value; None:
    all of them), its range and scale."""

    node: str
    param: str
    low: float
    high: float
    log: bool = True
    elements: tuple[int, ...] | None = None

    @property
    def name(self) -> str:
        where = f"[{','.join(map(str, self.elements))}]" if self.elements is not None else ""
        return f"{self.node}.{self.param}{where}"

    def start(self, config: RunConfig):
        value = config.node(self.node)[self.param]
        if isinstance(value, list):
            picked = [value[i] for i in (self.elements if self.elements is not None else range(len(value)))]
            if len(set(picked)) != 1:
                raise TuneError(f"search space: {self.name}: the shipped values {picked} differ; one dimension "
                                "sets its elements to one value (split it by elements)")
            return float(picked[0])
        return float(value)

    def apply(self, values: dict, value: float) -> None:
        """Set this dimension's value in ``values`` (node -> {param: value}, list parameters full)."""
        current = values[self.node][self.param]
        if isinstance(current, list):
            chosen = self.elements if self.elements is not None else range(len(current))
            values[self.node][self.param] = [value if i in chosen else v for i, v in enumerate(current)]
        else:
            values[self.node][self.param] = value


def D(node, param, low, high, *, log=True, elements=None) -> Dim:
    return Dim(node, param, float(low), float(high), log, None if elements is None else tuple(elements))


# The search space per scheme: the laws' key gains (names as the ROS parameters), ranges around the
# shipped values, log scale (gains act multiplicatively). Each range lies within the parameter's
# validated bounds (checked at both ends when quad tune starts).
SPACES: dict[str, tuple[Dim, ...]] = {
    "proposed": (
        D(ALT, "adiftsmc.lambda_z", 5.0, 500.0),
        D(ALT, "adiftsmc.beta_z", 0.01, 10.0),
        D(ALT, "adiftsmc.adaptation_rates", 0.005, 5.0, elements=(0,)),
        D(ALT, "adiftsmc.adaptation_rates", 0.002, 2.0, elements=(1, 2)),
        D(POS, "rbfnnbc.virtual_gain", 1.0, 64.0),
        D(POS, "rbfnnbc.error_gain", 2.0, 128.0),
        D(POS, "rbfnnbc.learning_rate", 0.002, 0.2),
        D(ATT, "nftsmc.rho", 0.5, 50.0, elements=(0, 1)),
        D(ATT, "nftsmc.rho", 0.8, 80.0, elements=(2,)),
        D(ATT, "nftsmc.lam", 0.1, 10.0),
        D(ATT, "nftsmc.reaching_gain", 1.0, 100.0),
        D(ATT, "nftsmc.terminal_gain", 1.0, 100.0),
        D(FDO, "fdo.lipschitz", 3.0, 200.0),
    ),
    "ab-abftsmc": (
        D(ALT, "ab.c1", 0.5, 200.0),
        D(ALT, "ab.c2_initial", 1.0, 50.0),  # <= ab.c2_max (50)
        D(ALT, "ab.adaptation_rate", 0.001, 10.0),
        D(POS, "ab.c1", 0.5, 100.0),
        D(POS, "ab.c2_initial", 1.0, 50.0),
        D(POS, "ab.adaptation_rate", 0.001, 10.0),
        D(ATT, "abftsmc.alpha", 2.0, 300.0),
        D(ATT, "abftsmc.initial_gain", 0.5, 50.0),  # <= abftsmc.gain_limit (50)
        D(ATT, "abftsmc.adaptation_rate", 1.0, 500.0),
    ),
    "ismc-bsmc": (
        D(ALT, "ismc.k1", 0.5, 400.0),
        D(ALT, "ismc.k3", 0.5, 100.0),
        D(ALT, "ismc.k4", 0.05, 20.0),
        D(POS, "ismc.k1", 0.5, 100.0),
        D(POS, "ismc.k3", 0.5, 100.0),
        D(POS, "ismc.k4", 0.05, 20.0),
        D(ATT, "bsmc.c1", 1.0, 200.0),
        D(ATT, "bsmc.k", 1.0, 200.0),
        D(ATT, "bsmc.eta_s", 0.1, 20.0),
    ),
    "pid": (
        D(ALT, "pid.position_gain", 0.2, 50.0),
        D(ALT, "pid.velocity_gain", 0.5, 200.0),
        D(ALT, "pid.velocity_integral_gain", 0.05, 200.0),
        D(POS, "pid.position_gain", 0.2, 50.0),
        D(POS, "pid.velocity_gain", 0.5, 100.0),
        D(POS, "pid.velocity_integral_gain", 0.05, 50.0),
        D(ATT, "pid.angle_gain", 1.0, 200.0, elements=(0, 1)),
        D(ATT, "pid.angle_gain", 0.5, 100.0, elements=(2,)),
        D(ATT, "pid.rate_gain", 5.0, 1000.0),
        D(ATT, "pid.rate_integral_gain", 1.0, 400.0),
    ),
}
