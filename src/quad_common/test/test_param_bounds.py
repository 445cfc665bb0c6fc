"""Parameter bounds keep every law finite: with any value the schemas accept (each numeric parameter of a
law at a corner of its range) and any input the plausibility bounds admit, every law's output stays
finite and no arithmetic error is raised. And values that overflowed a law before are refused."""

from __future__ import annotations

import math
import random

import pytest

from quad_altitude_ctrl.params import ALTITUDE_LAWS
from quad_attitude_ctrl.params import ATTITUDE_LAWS, inner_loop_from_params
from quad_bringup.graph_config import NODE_BY_NAME, load_run_config
from quad_common.law_api import AltitudeInputs, AttitudeInputs, AxisInputs, ObserverInputs, PositionInputs
from quad_common.params import MAX_MAGNITUDE, ParameterError
from quad_observer.params import observer_from_params
from quad_position_ctrl.params import POSITION_LAWS

CONFIG = load_run_config("paper")
LOOPS = {"altitude_controller": ALTITUDE_LAWS, "position_controller": POSITION_LAWS,
         "attitude_controller": ATTITUDE_LAWS}


def corner_values(node: str, prefixes, rng: random.Random, tries: int = 400):
    """Parameter sets of ``node`` with every numeric parameter under ``prefixes`` at a random corner of its
    range (or its default), each one accepted by the node's schema."""
    schema = NODE_BY_NAME[node].full_schema
    base = CONFIG.node(node)
    found = 0
    for _ in range(tries):
        values = dict(base)
        for p in schema.params:
            if not p.numeric or p.kind is int or not p.name.startswith(prefixes):
                continue
            low, low_open, high, high_open = p.effective_range()
            corners = [low * (1 + 1e-9) + 1e-15 if low_open else low, high * (1 - 1e-9) if high_open else high]
            if isinstance(base[p.name], list):
                values[p.name] = [rng.choice(corners) for _ in base[p.name]]
            else:
                values[p.name] = rng.choice(corners + [base[p.name]])
        try:
            yield schema.validate(values, node=node)
            found += 1
        except ParameterError:
            continue
        if found >= 40:
            return


def extreme(rng: random.Random, bound: float) -> float:
    return rng.choice([-bound, bound, 0.0, rng.uniform(-bound, bound), 1e-9])


def finite(values) -> bool:
    flat = values if isinstance(values, (list, tuple)) else (values,)
    return all(math.isfinite(v) for v in flat)


def extreme_axis(rng):
    """AxisInputs at the plausibility bounds' scale (positions 1e4 m, rates 1e3 m/s)."""
    return AxisInputs(extreme(rng, 1e4), extreme(rng, 1e3), extreme(rng, 1e4), extreme(rng, 1e3), extreme(rng, 1e4))


@pytest.mark.parametrize("node", sorted(LOOPS))
def test_every_law_stays_finite_at_the_corners_of_its_parameter_ranges(node):
    registry = LOOPS[node]
    rng = random.Random(hash(node) & 0xFFFF)
    checked = 0
    for law_name in registry.names:
        for values in corner_values(node, (law_name + ".",), rng):
            law = registry.build(values, name=law_name)
            dt = 1.0 / values["timing.outer_rate_hz"]
            for _ in range(5):
                if node == "attitude_controller":
                    args = (AttitudeInputs(*(tuple(extreme(rng, bound) for _ in range(3))
                                             for bound in (math.pi, 1e3, 1.5, 1e3, 3e5, 3e5)), extreme(rng, 4e3)),
                            1.0 / values["timing.inner_rate_hz"])
                elif node == "altitude_controller":
                    args = (AltitudeInputs(extreme_axis(rng)), dt)
                else:
                    args = (PositionInputs(extreme_axis(rng), extreme_axis(rng)), dt)
                out = law.update(*args)
                assert finite(out), (law_name, args, out)
            checked += 1
    assert checked >= 3 * len(registry.names)


def test_the_inner_loop_and_the_observer_stay_finite_at_the_corners():
    rng = random.Random(7)
    node = "attitude_controller"
    checked = 0
    for values in corner_values(node, ("mapping.", "command_filter.", "nftsmc."), rng):
        loop = inner_loop_from_params(values, ATTITUDE_LAWS.build(values))
        for _ in range(5):
            out = loop.update([extreme(rng, math.pi) for _ in range(3)], [extreme(rng, 1e3) for _ in range(3)],
                              [extreme(rng, 1e4) for _ in range(3)], [extreme(rng, 1e4) for _ in range(3)],
                              [extreme(rng, 3e5) for _ in range(3)])
            assert finite(out), out
        checked += 1
    for values in corner_values("disturbance_observer", ("fdo.",), rng):
        observer = observer_from_params(values)
        for _ in range(5):
            out = observer.update(ObserverInputs(tuple(extreme(rng, 1e3) for _ in range(3)),
                                                 tuple(extreme(rng, 1e4) for _ in range(3)), extreme(rng, 4e3)), 0.002)
            assert finite(out), out
        checked += 1
    assert checked >= 6


@pytest.mark.parametrize("override", [
    "attitude_controller.nftsmc.exponent_q=1.0e+308",  # overflowed sig(e, q) in mathops (OverflowError)
    "attitude_controller.nftsmc.rho=[1e308, 1e308, 1e308]",  # every command non-finite
    "altitude_controller.adiftsmc.lambda_z=1e7",
    "attitude_controller.nftsmc.lam=[1e-300, 1.0, 1.0]",  # 1 / (lam r) overflows
    "/**.model.mass=1e-300",
])
def test_values_that_overflowed_a_law_are_refused_with_the_rule(override):
    with pytest.raises(ParameterError, match="must be"):
        load_run_config("paper", [override])


def test_exponent_floats_are_numbers_as_rcl_reads_them():
    config = load_run_config("paper", ["altitude_controller.adiftsmc.boundary_layer=5e-2"])
    assert config.node("altitude_controller")["adiftsmc.boundary_layer"] == 0.05
    assert MAX_MAGNITUDE == 1e6
