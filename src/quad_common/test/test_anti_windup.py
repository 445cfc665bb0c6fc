"""Anti-windup of every law (``anti_windup(excess)``, quad_common.axis_laws.taken_back): without ROS.

The rule: after an update, the state step is taken back where it moved the output further in the
direction the actuators could not deliver (excess = commanded - delivered > 0: they delivered less),
and kept otherwise; an excess of 0 changes nothing, so a run without saturation is bit-identical."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from quad_altitude_ctrl.params import ALTITUDE_LAWS
from quad_attitude_ctrl.params import ATTITUDE_LAWS
from quad_bringup.graph_config import load_run_config
from quad_common.law_api import AltitudeInputs, AttitudeInputs, AxisInputs, PositionInputs
from quad_position_ctrl.params import POSITION_LAWS

# RBFNNBC's position filter (docs/paper-notes.md P8) is an estimator of the measured position, not a state
# anti-windup takes back: off here, so that the last update's state step is the weight step alone.
CONFIG = load_run_config("paper", ["position_controller.pid.velocity_derivative_gain=[0.0, 0.0]",
                                   "position_controller.rbfnnbc.position_filter=0.0"])
# (inputs, dt) of two consecutive samples, far enough from the reference that every state moves.
OUTER_ARGS = {
    "altitude": [(AltitudeInputs(AxisInputs(1.01, 0.45, 1.0, 0.5, -0.2)), 0.01),
                 (AltitudeInputs(AxisInputs(1.012, 0.46, 1.0, 0.5, -0.2)), 0.01)],
    "position": [(PositionInputs(AxisInputs(0.2, 0.5, 1.0, 0.3, 0.1), AxisInputs(-0.3, -0.4, 0.5, -0.2, 0.0)), 0.01),
                 (PositionInputs(AxisInputs(0.21, 0.45, 1.0, 0.3, 0.1), AxisInputs(-0.31, -0.38, 0.5, -0.2, 0.0)),
                  0.01)],
}
ATTITUDE_ARGS = [(AttitudeInputs((0.1, -0.2, 0.3), (0.5, -0.4, 0.2), (0.0, 0.1, 0.25), (0.1, 0.0, 0.2),
                                 (0.0, 0.0, 0.0), (0.3, -0.1, 0.05), 20.0), 0.002),
                 (AttitudeInputs((0.102, -0.201, 0.3005), (0.45, -0.41, 0.21), (0.0, 0.1, 0.25), (0.1, 0.0, 0.2),
                                 (0.0, 0.0, 0.0), (0.3, -0.1, 0.05), 20.0), 0.002)]
LAWS = ([("altitude", name) for name in ALTITUDE_LAWS.names] + [("position", name) for name in POSITION_LAWS.names]
        + [("attitude", name) for name in ATTITUDE_LAWS.names])
REGISTRY = {"altitude": (ALTITUDE_LAWS, "altitude_controller"), "position": (POSITION_LAWS, "position_controller"),
            "attitude": (ATTITUDE_LAWS, "attitude_controller")}
STATELESS = {("attitude", "nftsmc"), ("attitude", "bsmc")}


def build(loop, name):
    registry, node = REGISTRY[loop]
    return registry.build(CONFIG.node(node), name=name)


def args_of(loop):
    return ATTITUDE_ARGS if loop == "attitude" else OUTER_ARGS[loop]


def output_at(law, args):
    """The output ``law`` gives for ``args``, leaving ``law`` as it is."""
    return np.atleast_1d(np.asarray(copy.deepcopy(law).update(*args), dtype=float))


def excess_like(loop, sign):
    return sign * {"altitude": 1.0, "position": np.ones(2), "attitude": np.ones(3)}[loop]


def as_law_excess(loop, values):
    return float(values) if loop == "altitude" else tuple(float(v) for v in values)


@pytest.mark.parametrize("loop,name", LAWS)
def test_no_excess_changes_nothing(loop, name):
    first, second = args_of(loop)
    law, reference = build(loop, name), build(loop, name)
    law.update(*first)
    reference.update(*first)
    law.anti_windup(as_law_excess(loop, excess_like(loop, 0.0)))
    assert np.array_equal(output_at(law, second), output_at(reference, second))


@pytest.mark.parametrize("loop,name", [law for law in LAWS if law[0:2] != ("altitude", "adiftsmc")])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_step_is_taken_back_only_where_it_pushed_into_the_saturation(loop, name, sign):
    first, second = args_of(loop)
    before = build(loop, name)
    for _ in range(3):  # a few samples, so adaptive gains are off their starting bounds
        before.update(*first)
    after = copy.deepcopy(before)
    after.update(*first)
    effect = output_at(after, second) - output_at(before, second)  # what the last step did to the output
    law = copy.deepcopy(after)
    law.anti_windup(as_law_excess(loop, excess_like(loop, sign)))
    got, kept, taken_back = output_at(law, second), output_at(after, second), output_at(before, second)
    if (loop, name) in STATELESS:
        assert np.array_equal(got, kept)
        return
    assert np.any(effect != 0.0), "the test inputs must move the state"
    for i, e in enumerate(effect):
        assert got[i] == (taken_back[i] if e * sign > 0.0 else kept[i]), (i, e, sign)
    # Only the last step is taken back, and only once.
    law.anti_windup(as_law_excess(loop, excess_like(loop, sign)))
    assert np.array_equal(output_at(law, second), got)


def test_adiftsmc_freezes_sigma_and_each_gain_in_the_saturated_direction():
    law = build("altitude", "adiftsmc")
    first, _ = args_of("altitude")
    for _ in range(5):
        law.update(*first)
    sigma0, gains0 = law.sigma, law.adaptive_gains
    law.update(*first)
    sigma1, gains1 = law.sigma, law.adaptive_gains
    direction = law._step[2]
    assert sigma1 != sigma0 and all(a != b for a, b in zip(gains0, gains1)) and direction != 0.0
    # Vz falls as sigma grows, and moves by -w_i sat(S/phi) per unit of a_i.
    for excess in (1.0, -1.0):
        trial = copy.deepcopy(law)
        trial.anti_windup(excess)
        sigma_pushed = -(sigma1 - sigma0) * excess > 0.0
        assert trial.sigma == (sigma0 if sigma_pushed else sigma1)
        for a0, a1, got in zip(gains0, gains1, trial.adaptive_gains):
            pushed = -(a1 - a0) * direction * excess > 0.0
            assert got == (a0 if pushed else a1)


@pytest.mark.parametrize("loop,name", LAWS)
def test_align_and_reset_forget_the_step(loop, name):
    first, second = args_of(loop)
    law = build(loop, name)
    law.update(*first)
    previous = law.update(*first)
    law.align(previous, second[0])
    aligned = output_at(law, second)
    law.anti_windup(as_law_excess(loop, excess_like(loop, 1.0)))
    assert np.array_equal(output_at(law, second), aligned)  # nothing left to take back after a switch
    law.reset()
    fresh = build(loop, name)
    law.anti_windup(as_law_excess(loop, excess_like(loop, -1.0)))
    assert np.array_equal(output_at(law, second), output_at(fresh, second))
