"""Parameter files: typed, range-checked, complete, with errors that name file, node, parameter, rule."""

import pytest

from quad_common.params import (
    Param,
    ParameterError,
    ParamSchema,
    divides,
    dump_parameter_file,
    less_than,
    load_node_parameters,
    read_parameter_file,
)

SCHEMA = ParamSchema(
    (
        Param("gain", float, "a gain", low=0.0, low_open=True),
        Param("rate_hz", float, "a rate", low=1.0),
        Param("base_hz", float, "a base rate", low=1.0),
        Param("q", float, "q"),
        Param("r", float, "r"),
        Param("mode", str, "a mode", choices=("a", "b")),
        Param("vec", list, "a vector", length=3, low=0.0),
        Param("count", int, "a count", low=1),
        Param("enabled", bool, "a switch"),
    ),
    (divides("rate_hz", "base_hz"), less_than("q", "r")),
)
GOOD = """
node:
  ros__parameters:
    gain: 2.0
    rate_hz: 100.0
    base_hz: 500.0
    q: 3
    r: 5
    mode: a
    vec: [1, 2, 3]
    count: 4
    enabled: true
"""


def write(tmp_path, text, name="p.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_complete_file_loads_with_converted_types(tmp_path):
    values = load_node_parameters([write(tmp_path, GOOD)], "node", SCHEMA)
    assert values["q"] == 3.0 and isinstance(values["q"], float)
    assert values["vec"] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("old,new,param,rule", [
    ("gain: 2.0", "gain: -1.0", "gain", "in [1e-12, 1e+06]"),
    ("gain: 2.0", "gain: fast", "gain", "must be a number"),
    ("gain: 2.0", "", "gain", "is missing"),
    ("rate_hz: 100.0", "rate_hz: 300.0", "rate_hz", "must divide 'base_hz'"),
    ("q: 3", "q: 7", "q", "must be less than 'r'"),
    ("mode: a", "mode: c", "mode", "must be one of a, b"),
    ("vec: [1, 2, 3]", "vec: [1, 2]", "vec", "must have 3 elements"),
    ("vec: [1, 2, 3]", "vec: [1, -2, 3]", "vec", "in [0.0, 1e+06]"),
    ("count: 4", "count: 4.5", "count", "must be an integer"),
    ("enabled: true", "enabled: 1", "enabled", "must be a bool"),
    ("enabled: true", "enabled: true\n    extra: 1", "extra", "is not a parameter"),
    ("gain: 2.0", "gain: .nan", "gain", "must be finite"),
])
def test_bad_values_name_file_node_parameter_and_rule(tmp_path, old, new, param, rule):
    path = write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ParameterError) as info:
        load_node_parameters([path], "node", SCHEMA)
    err = info.value
    assert err.param == param and err.node == "node" and err.source == str(path)
    assert rule in str(err) and str(path) in str(err)


@pytest.mark.parametrize("text,rule", [
    ("", "must be a mapping"),
    ("node: [1, 2", "not valid YAML"),
    ("node:\n  gain: 1", "no 'ros__parameters'"),
    ("- a\n- b", "must be a mapping"),
])
def test_malformed_files_are_refused(tmp_path, text, rule):
    with pytest.raises(ParameterError, match=rule):
        read_parameter_file(write(tmp_path, text))


def test_unreadable_file_is_refused(tmp_path):
    with pytest.raises(ParameterError, match="cannot be read"):
        read_parameter_file(tmp_path / "missing.yaml")


def test_wildcard_section_applies_and_later_files_win(tmp_path):
    base = write(tmp_path, GOOD.replace("    gain: 2.0\n", ""), "base.yaml")
    shared = write(tmp_path, "/**:\n  ros__parameters:\n    gain: 5.0\n", "shared.yaml")
    override = write(tmp_path, "node:\n  ros__parameters:\n    gain: 7.0\n", "over.yaml")
    assert load_node_parameters([shared, base], "node", SCHEMA)["gain"] == 5.0
    assert load_node_parameters([shared, base, override], "node", SCHEMA)["gain"] == 7.0


def test_dump_round_trips(tmp_path):
    values = load_node_parameters([write(tmp_path, GOOD)], "node", SCHEMA)
    again = write(tmp_path, dump_parameter_file({"node": values}), "again.yaml")
    assert load_node_parameters([again], "node", SCHEMA) == values


def test_runtime_change_is_validated_against_the_full_set(tmp_path):
    values = load_node_parameters([write(tmp_path, GOOD)], "node", SCHEMA)
    with pytest.raises(ParameterError, match="must be less than 'r'"):
        SCHEMA.validate_change(values, {"q": 9.0})
    assert SCHEMA.validate_change(values, {"q": 4.0})["q"] == 4.0
