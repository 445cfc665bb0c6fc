"""Law registries and runtime switching, with stand-in laws (the mechanism, not the control)."""

from dataclasses import dataclass

import pytest

from quad_common.gains import Gains, gain
from quad_common.law_api import LawSpec
from quad_common.laws import LawRegistry, LawSwitcher, parse_schedule
from quad_common.params import ParameterError
from quad_common.shared_params import SHARED_SCHEMA


@dataclass(frozen=True)
class KGains(Gains):
    k: float = gain(1.0, "gain k", low=0.0)


class Gain:
    """A stand-in law: output = k * input + integrator; align() seeds the integrator; set_gains keeps it."""

    def __init__(self, gains):
        self.gains, self.k, self.integrator = gains, gains.k, 0.0

    def reset(self):
        self.integrator = 0.0

    def set_gains(self, gains):
        self.gains, self.k = gains, gains.k

    def update(self, x, dt):
        self.integrator += dt * x
        return self.k * x + self.integrator

    def align(self, previous_output, x):
        self.integrator = previous_output - self.k * x


BUILT = []


def builder(name):
    def build(gains, context):
        BUILT.append(name)
        return Gain(gains)
    return build


REGISTRY = LawRegistry("test", (LawSpec("a", "law a", KGains, builder("a")),
                                LawSpec("b", "law b", KGains, builder("b"))))
SCHEMA = SHARED_SCHEMA + REGISTRY.schema


def shared_values():
    from quad_bringup.graph_config import load_run_config

    plant = load_run_config("paper").node("plant")
    return {name: plant[name] for name in SHARED_SCHEMA.names}


VALUES = SCHEMA.validate({**shared_values(), "controller": "a", "schedule": [], "a.k": 1.0, "b.k": 3.0})


def test_every_law_is_preloaded_and_the_parameter_picks_the_active_one():
    BUILT.clear()
    switcher = LawSwitcher(REGISTRY, SCHEMA, VALUES)
    assert sorted(BUILT) == ["a", "b"] and switcher.active is switcher.laws["a"]


def test_a_refused_change_names_the_rule_and_changes_nothing():
    switcher = LawSwitcher(REGISTRY, SCHEMA, VALUES)
    for bad, rule in [({"controller": "c"}, "must be one of a, b"), ({"b.k": -1.0}, r"in \[0.0, 1e\+06\]"),
                      ({"b.k": "fast"}, "must be a number")]:
        with pytest.raises(ParameterError, match=rule):
            switcher.request(bad)
    assert switcher.pending is None and switcher.values == VALUES
    assert switcher.apply_pending(5, 1.0, 1.0) is None and switcher.active_name == "a"


def test_changes_merged_between_two_ticks_are_all_in_the_record():
    """Issue 15, item 11: switches merged between ticks left no record of their own."""
    switcher = LawSwitcher(REGISTRY, SCHEMA, VALUES)
    switcher.request({"controller": "b"})
    switcher.request({"controller": "a"})
    record = switcher.apply_pending(3)
    assert record["from"] == record["to"] == "a"
    assert record["requests"] == [{"controller": "b"}, {"controller": "a"}]


def test_a_switch_waits_for_the_tick_boundary_and_is_bumpless():
    switcher = LawSwitcher(REGISTRY, SCHEMA, VALUES)
    last = switcher.active.update(0.5, 0.01)
    switcher.request({"controller": "b"})
    assert switcher.active_name == "a"  # nothing changes before the boundary
    record = switcher.apply_pending(7, last, 0.5)
    assert record == {"tick": 7, "from": "a", "to": "b", "changed": ["controller"], "requests": [{"controller": "b"}]}
    # The new law's first output, for the same input, equals the previous law's last output.
    assert switcher.active.update(0.5, 0.0) == pytest.approx(last)


def test_a_gain_change_reaches_only_that_law_and_keeps_its_state():
    switcher = LawSwitcher(REGISTRY, SCHEMA, VALUES)
    a, b = switcher.laws["a"], switcher.laws["b"]
    a.update(1.0, 0.5)  # integrator 0.5
    switcher.request({"a.k": 2.0})
    record = switcher.apply_pending(1)
    assert record["changed"] == ["a.k"] and switcher.laws["a"] is a and a.k == 2.0 and a.integrator == 0.5
    assert switcher.laws["b"] is b and b.k == 3.0


def test_schedule_requests_changes_when_their_time_comes():
    values = dict(VALUES, schedule=["2.0:controller=b", "1.0:b.k=4"])
    switcher = LawSwitcher(REGISTRY, SCHEMA, SCHEMA.validate(values))
    switcher.due(0.5)
    assert switcher.pending is None
    switcher.due(1.0)
    assert switcher.apply_pending(500, 0.0, 0.0)["changed"] == ["b.k"]
    switcher.due(2.0)
    assert switcher.apply_pending(1000, 0.0, 0.0)["to"] == "b" and switcher.active.k == 4.0


@pytest.mark.parametrize("entry", ["x:controller=b", "1.0", "1.0:", "-1:controller=b", "1.0:=3"])
def test_malformed_schedule_entries_are_refused(entry):
    with pytest.raises(ValueError, match="schedule entry"):
        parse_schedule([entry])
    with pytest.raises(ParameterError, match="schedule"):
        SCHEMA.validate(dict(VALUES, schedule=[entry]))
