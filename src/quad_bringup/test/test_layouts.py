"""Process layouts (quad_bringup.layouts): the shipped ones place every node once; a layout that does not is
refused before anything starts, naming the node."""

from __future__ import annotations

import pytest

from quad_bringup.graph_config import load_run_config
from quad_bringup.graph_run import launch_overrides, process_argv
from quad_bringup.layouts import PRESETS, load_layout
from quad_bringup.run_request import RunRequest
from quad_common.params import ParameterError
from quad_common.shared_params import GRAPH_NODE_NAMES


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_shipped_layout_places_every_node_exactly_once(name):
    layout = load_layout(name)
    placed = [n for nodes in layout.groups.values() for n in nodes]
    assert sorted(placed) == sorted(GRAPH_NODE_NAMES)
    assert {layout.process_of(n) for n in GRAPH_NODE_NAMES} == set(layout.groups)


@pytest.mark.parametrize("groups, words", [
    ("a: [plant, recorder]\n  b: [reference]", ["in no group", "altitude_controller", "scene"]),
    ("a: [plant, recorder, reference]\n  b: [reference, altitude_controller, position_controller, "
     "disturbance_observer, attitude_controller, scene]", ["'reference'", "two groups", "'a'", "'b'"]),
    ("a: [plant, recorder, plant]\n  b: [reference, altitude_controller, position_controller, "
     "disturbance_observer, attitude_controller, scene]", ["'plant'", "twice"]),
    ("a: [plant, recorder, planner]", ["unknown node 'planner'", "group 'a'"]),
    ("plant: [plant, recorder]", ["bears the name of a node"]),
    ("'a b': [plant]", ["no process name"]),
    ("a: []", ["one or more node names"]),
])
def test_a_layout_that_misplaces_a_node_is_refused_naming_it(tmp_path, groups, words):
    path = tmp_path / "layout.yaml"
    path.write_text(f"groups:\n  {groups}\n")
    with pytest.raises(ParameterError) as err:
        load_layout(str(path))
    text = str(err.value)
    assert "graph.layout" in text and str(path) in text
    for word in words:
        assert word in text, text


def test_unknown_layouts_and_unreadable_files_are_refused(tmp_path):
    with pytest.raises(ParameterError, match="unknown layout 'bunches'.*per-node"):
        load_layout("bunches")
    with pytest.raises(ParameterError, match="cannot read the layout file"):
        load_layout(str(tmp_path / "missing.yaml"))
    (tmp_path / "bad.yaml").write_text("groups: [plant\n")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_layout(str(tmp_path / "bad.yaml"))
    (tmp_path / "keys.yaml").write_text("groups: {a: [plant]}\nprocesses: 3\n")
    with pytest.raises(ParameterError, match="unknown key"):
        load_layout(str(tmp_path / "keys.yaml"))


def test_the_layout_is_a_validated_parameter_of_the_run(tmp_path):
    """graph.layout goes through the run's validation (a scenario, --set, --layout): a bad one stops the run
    before anything starts; a file's path is made absolute in every node."""
    with pytest.raises(ParameterError, match="unknown layout"):
        load_run_config("paper", ["/**.graph.layout=bunches"])
    path = tmp_path / "l.yaml"
    path.write_text("groups:\n  all: [plant, reference, altitude_controller, position_controller, "
                    "disturbance_observer, attitude_controller, scene, recorder]\n")
    config = load_run_config("paper", [f"/**.graph.layout={path}"])
    assert {v["graph.layout"] for v in config.values.values()} == {str(path.resolve())}
    assert load_run_config("paper").node("plant")["graph.layout"] == "per-node"


def test_compose_is_layout_composed_and_conflicts_with_another():
    assert launch_overrides(RunRequest(compose=True)) == ["/**.graph.layout=composed"]
    assert launch_overrides(RunRequest(layout="loops")) == ["/**.graph.layout=loops"]
    assert launch_overrides(RunRequest()) == []
    with pytest.raises(ParameterError, match="--compose"):
        launch_overrides(RunRequest(compose=True, layout="loops"))
    assert launch_overrides(RunRequest(priority=20)) == ["/**.graph.priority=20"]


def test_a_group_of_one_runs_the_node_itself_and_a_group_of_several_a_container(tmp_path):
    layout = load_layout("loops")
    io = process_argv(layout, "io", tmp_path / "p.yaml", tmp_path / "bag")
    assert io[2:5] == ["quad_bringup.container", "--nodes", "plant,recorder"]
    assert f"recorder:output_dir:={tmp_path / 'bag'}" in io
    per_node = load_layout("per-node")
    assert process_argv(per_node, "plant", tmp_path / "p.yaml", tmp_path / "bag")[2] == "quad_plant.plant_node"
    recorder = process_argv(per_node, "recorder", tmp_path / "p.yaml", tmp_path / "bag")
    assert recorder[2] == "quad_recording.recorder_node"
