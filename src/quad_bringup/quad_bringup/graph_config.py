"""The graph's nodes, their parameter files and schemas, and loading a validated run configuration.

One table (``NODES``) says which node reads which files and which schema validates them. The in-process
simulator and the multi-process bring-up both load a run through :func:`load_run_config`, so both see the
same values, validated the same way, before anything starts.

Besides each node's own rules, a run has rules across nodes (:func:`check_run`): the shared values agree,
and the vehicle can fly the reference (quad_reference.feasibility: the attitude controller's tilt and
Vz limits, the rotors, the plant's failure limits). A :class:`ParameterLayer` is a parameter file held in
memory (a scenario distribution's member, quad_bringup.distribution): :func:`load_run_config` applies
layers after the scenario, and :func:`with_layer` applies one to a loaded configuration (a study builds
the base once and each member from it).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from quad_altitude_ctrl.params import altitude_schema
from quad_attitude_ctrl.params import attitude_schema
from quad_bringup.data_files import package_data_dir
from quad_common.params import (
    ParameterError,
    ParamSchema,
    dump_parameter_file,
    load_node_parameters,
    load_yaml,
    read_parameter_file,
    yaml_error_text,
)
from quad_common.shared_params import SHARED_SCHEMA
from quad_observer.params import FDO_SCHEMA
from quad_plant.params import PLANT_SCHEMA, limits_from_params, true_params_from_params
from quad_position_ctrl.params import position_schema
from quad_reference.feasibility import Envelope, first_violation, tick_times
from quad_reference.params import REFERENCE_SCHEMA, reference_from_params
from quad_viz.params import SCENE_SCHEMA

CONFIG_DIR = package_data_dir("config")
SCENARIO_DIR = package_data_dir("scenarios")
COMMON_FILE = "common.yaml"


@dataclass(frozen=True)
class NodeSpec:
    name: str  # ROS node name
    executable: str  # console entry point
    component: str  # "module:Class": the node's process (python -m module) and its class (a container's component)
    config_file: str  # its own file in CONFIG_DIR (besides common.yaml)
    # Its own parameters (the shared model/timing come on top), built on first use: a controller's come
    # from the laws installed (quad_common.law_plugins), and a broken plugin is then a parameter error.
    schema_of: Callable[[], ParamSchema]
    # Another node whose own values this node also receives, copied after validation (the scene draws the
    # reference node's trajectory ahead); they are set on that node, never on this one.
    borrows: str | None = None

    @property
    def schema(self) -> ParamSchema:
        return self.schema_of()

    @property
    def full_schema(self) -> ParamSchema:
        return SHARED_SCHEMA + self.schema

    @property
    def module(self) -> str:
        return self.component.partition(":")[0]


NODES: tuple[NodeSpec, ...] = (
    NodeSpec("plant", "plant_node", "quad_plant.plant_node:PlantNode", "plant.yaml", lambda: PLANT_SCHEMA),
    NodeSpec("reference", "reference_node", "quad_reference.reference_node:ReferenceNode", "reference.yaml",
             lambda: REFERENCE_SCHEMA),
    NodeSpec("altitude_controller", "altitude_node", "quad_altitude_ctrl.altitude_node:AltitudeNode", "altitude.yaml",
             altitude_schema),
    NodeSpec("position_controller", "position_node", "quad_position_ctrl.position_node:PositionNode", "position.yaml",
             position_schema),
    NodeSpec("disturbance_observer", "observer_node", "quad_observer.observer_node:ObserverNode", "observer.yaml",
             lambda: FDO_SCHEMA),
    NodeSpec("attitude_controller", "attitude_node", "quad_attitude_ctrl.attitude_node:AttitudeNode", "attitude.yaml",
             attitude_schema),
    NodeSpec("scene", "scene_node", "quad_viz.scene_node:SceneNode", "scene.yaml", lambda: SCENE_SCHEMA,
             borrows="reference"),
)
NODE_BY_NAME = {n.name: n for n in NODES}


# Schemes: which law runs in each loop, and whether the attitude law compensates the observer's
# estimate. The paper compares its scheme against [40] (AB / ABFTSMC) and [45] (ISMC / BSMC); PID is the
# cascade practitioners would pick. Presets are plain overrides, applied before the user's --set. The
# baselines fly the unbounded desired-angle filter their gains were tuned with (docs/paper-notes.md T17:
# the authority bound cost AB/ABFTSMC and ISMC/BSMC Monte Carlo members).
_LINEAR_COMMAND_FILTER = "attitude_controller.command_filter.authority_share=0.0"
SCHEMES: dict[str, tuple[str, ...]] = {
    "proposed": ("altitude_controller.controller=adiftsmc", "position_controller.controller=rbfnnbc",
                 "attitude_controller.controller=nftsmc", "attitude_controller.use_observer=true"),
    "ab-abftsmc": ("altitude_controller.controller=ab", "position_controller.controller=ab",
                   "attitude_controller.controller=abftsmc", "attitude_controller.use_observer=false",
                   _LINEAR_COMMAND_FILTER),
    "ismc-bsmc": ("altitude_controller.controller=ismc", "position_controller.controller=ismc",
                  "attitude_controller.controller=bsmc", "attitude_controller.use_observer=false",
                  _LINEAR_COMMAND_FILTER),
    "pid": ("altitude_controller.controller=pid", "position_controller.controller=pid",
            "attitude_controller.controller=pid", "attitude_controller.use_observer=false", _LINEAR_COMMAND_FILTER),
}


def active_controllers(config: RunConfig) -> dict:
    """Which law each loop starts with, and whether the observer's estimate is compensated."""
    return {"altitude": config.node("altitude_controller")["controller"],
            "position": config.node("position_controller")["controller"],
            "attitude": config.node("attitude_controller")["controller"],
            "use_observer": config.node("attitude_controller")["use_observer"]}


def scheme_overrides(scheme: str | None) -> tuple[str, ...]:
    if scheme is None:
        return ()
    if scheme not in SCHEMES:
        raise ParameterError("--scheme", f"unknown scheme {scheme!r} (known: {', '.join(SCHEMES)})")
    return SCHEMES[scheme]


def resolve_scenario(name_or_path: str | None) -> Path | None:
    """A scenario is a ROS parameter file of overrides: a shipped name (``paper``) or a path."""
    if name_or_path is None:
        return None
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise ParameterError("<scenario>", f"file {path} does not exist")
        return path
    shipped = SCENARIO_DIR / f"{name_or_path}.yaml"
    if not shipped.is_file():
        known = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))
        raise ParameterError("<scenario>", f"unknown scenario {name_or_path!r} (known: {', '.join(known)})")
    return shipped


def parse_override(text: str) -> tuple[str, str, Any]:
    """``node.param.path=value`` (value parsed as YAML) -> (node, param, value)."""
    if "=" not in text:
        raise ParameterError(text, "override must look like NODE.PARAM=VALUE")
    key, raw = text.split("=", 1)
    node, _, param = key.partition(".")
    if node not in NODE_BY_NAME and node != "/**":
        raise ParameterError(key, f"unknown node {node!r} (known: {', '.join(NODE_BY_NAME)})")
    if not param:
        raise ParameterError(key, "override must name a parameter after the node")
    try:
        value = load_yaml(raw)
    except yaml.YAMLError as err:
        raise ParameterError(key, f"value {raw!r} is not valid YAML: {yaml_error_text(err)}") from None
    return node, param, value


@dataclass(frozen=True)
class ParameterLayer:
    """A parameter file held in memory: node -> flat parameters, applied like a scenario file (each node's
    values validated as a whole). ``source`` names it in error messages."""

    source: str
    sections: Mapping[str, Mapping[str, Any]]


@dataclass
class RunConfig:
    """Validated parameters of every node, and the files they came from."""

    values: dict[str, dict[str, Any]]  # node -> flat parameters (shared ones included)
    files: dict[str, list[Path]]  # node -> parameter files in the order applied

    def node(self, name: str) -> dict[str, Any]:
        return self.values[name]

    def dump(self) -> str:
        """The effective parameters of every node as one ROS parameter file (``params.yaml``)."""
        return dump_parameter_file(self.values)


def is_distribution(path: str | Path) -> bool:
    """Whether a YAML file is a scenario distribution (its top level is a ``distribution`` mapping)."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False  # the scenario reader reports what is wrong with it
    return isinstance(data, Mapping) and "distribution" in data


def load_run_config(scenario: str | None = "paper", overrides: list[str] = (),
                    config_dir: Path = CONFIG_DIR, scheme: str | None = None, *,
                    layers: tuple[ParameterLayer, ...] = ()) -> RunConfig:
    """Load and validate every node's parameters: config files, then the scenario, then ``layers``, then
    the scheme's presets, then overrides. A scenario distribution is refused here: one of its members is
    loaded by quad_bringup.distribution.load_member_config."""
    from_command_line = bool(overrides)
    overrides = [*scheme_overrides(scheme), *overrides]
    scenario_path = resolve_scenario(scenario)
    if scenario_path is not None and is_distribution(scenario_path):
        raise ParameterError("<scenario>", f"file {scenario_path} is a scenario distribution: choose a member "
                             "(quad run --member N; quad distribution member FILE N writes one as a scenario)")
    if scenario_path is not None:
        sections = read_parameter_file(scenario_path)  # validates the file's shape early
        unknown = set(sections) - set(NODE_BY_NAME) - {"/**"}
        if unknown:
            raise ParameterError("<scenario>", f"unknown node section(s) {sorted(unknown)}",
                                 source=str(scenario_path))
    values, files = {}, {}
    for spec in NODES:
        node_files = [config_dir / COMMON_FILE, config_dir / spec.config_file]
        if scenario_path is not None:
            node_files.append(scenario_path)
        loaded = load_node_parameters(node_files, spec.name, spec.full_schema)
        values[spec.name], files[spec.name] = loaded, node_files
    for layer in layers:
        values = _apply_layer(values, layer)
    for text in overrides:
        node, param, value = parse_override(text)
        targets = list(NODE_BY_NAME) if node == "/**" else [node]
        for target in targets:
            spec = NODE_BY_NAME[target]
            if param not in spec.full_schema.names:
                if node == "/**":
                    continue
                raise ParameterError(param, "is not a parameter of this node", node=target)
            changed = dict(values[target])
            changed[param] = value
            values[target] = spec.full_schema.validate(changed, node=target, source="the command line (--set)")
    source = layers[-1].source if layers else (str(scenario_path) if scenario_path else None)
    if from_command_line:  # where the values that break a rule across nodes came from
        source = "the command line (--set)" + (f" on top of {source}" if source else "")
    check_run(values, source)
    return RunConfig(values, files)


def parameter_file_layer(path: str | Path) -> ParameterLayer:
    """A ROS parameter file (``quad run --params``) as a layer; its nodes are checked when it is applied."""
    return ParameterLayer(str(path), read_parameter_file(path))


def with_layer(config: RunConfig, layer: ParameterLayer) -> RunConfig:
    """``config`` with ``layer`` applied on top, validated as :func:`load_run_config` validates layers."""
    values = _apply_layer(config.values, layer)
    check_run(values, layer.source)
    return RunConfig(values, config.files)


def _apply_layer(values: dict[str, dict[str, Any]], layer: ParameterLayer) -> dict[str, dict[str, Any]]:
    out = dict(values)
    for node, changes in layer.sections.items():
        if node not in NODE_BY_NAME:
            raise ParameterError("<layer>", f"unknown node section {node!r} (known: {', '.join(NODE_BY_NAME)})",
                                 source=layer.source)
        out[node] = NODE_BY_NAME[node].full_schema.validate({**values[node], **changes}, node=node,
                                                            source=layer.source)
    return out


def check_run(values: dict[str, dict[str, Any]], source: str | None = None) -> None:
    """The rules across nodes (``source``: the scenario or layer to name in an error); makes a trajectory
    file's path absolute (the nodes may run in another directory) and copies a lender's values into the
    nodes that borrow them (NodeSpec.borrows)."""
    _check_shared_agree(values)
    _check_across_nodes(values)
    _check_layout(values, source)
    reference = values["reference"]
    if reference["trajectory.type"] == "csv":
        reference["csv.file"] = str(Path(reference["csv.file"]).resolve())
    try:
        _check_trajectory(values)
    except ParameterError as err:
        raise ParameterError(err.param, err.rule, node=err.node, source=err.source or source) from None
    for spec in NODES:  # last, so that a borrower gets the lender's final values (absolute paths included)
        if spec.borrows:
            lender = NODE_BY_NAME[spec.borrows]
            values[spec.name] = {**values[spec.name], **{n: values[lender.name][n] for n in lender.schema.names}}


def _check_layout(values: dict[str, dict[str, Any]], source: str | None) -> None:
    """The process layout must place every node exactly once (quad_bringup.layouts); a layout file's path is
    made absolute in every node (the shared values stay equal)."""
    from quad_bringup.layouts import PRESETS, load_layout

    value = values["plant"]["graph.layout"]
    load_layout(value, source)
    if value not in PRESETS:
        for node in values.values():
            node["graph.layout"] = str(Path(value).resolve())


def _check_trajectory(values: dict[str, dict[str, Any]]) -> None:
    """The vehicle must be able to fly the reference (quad_reference.feasibility), at every tick of the run."""
    plant, attitude = values["plant"], values["attitude_controller"]
    true = true_params_from_params(plant)
    limits = limits_from_params(plant)
    envelope = Envelope(
        gravity=attitude["model.gravity"], max_tilt_rad=attitude["mapping.max_tilt"],
        vz_min=attitude["mapping.vz_min"], vz_max=attitude["mapping.vz_max"], true_mass=true.mass,
        max_thrust_n=4.0 * true.thrust_factor * plant["model.rotor_speed_max"] ** 2,
        max_abs_position_m=limits.max_abs_position_m, max_speed_m_s=limits.max_speed_m_s,
        max_rate_rad_s=limits.max_rate_rad_s)
    times = tick_times(plant["duration_s"], plant["timing.inner_rate_hz"])
    problem = first_violation(reference_from_params(values["reference"]), times, envelope)
    if problem is not None:
        kind = values["reference"]["trajectory.type"]
        raise ParameterError("trajectory.type", f"({kind}) {problem}", node="reference")

def _check_across_nodes(values: dict[str, dict[str, Any]]) -> None:
    """Rules that tie one node's parameters to another's (checked once every override is in)."""
    lag = values["plant"]["rotor.time_constant_s"]
    if lag > 0.0 and values["disturbance_observer"]["torque_source"] != "telemetry":
        raise ParameterError("torque_source", f"must be 'telemetry' when the plant's rotors lag "
                             f"(plant.rotor.time_constant_s = {lag!r}): the commanded torques are then not the "
                             "ones the rotors apply", node="disturbance_observer")


def _check_shared_agree(values: dict[str, dict[str, Any]]) -> None:
    """The shared model, timing and graph values must be the same in every node: a plant ticking at
    another rate than its controllers think would silently break the cascade."""
    reference = values[NODES[0].name]
    for spec in NODES[1:]:
        for name in SHARED_SCHEMA.names:
            if values[spec.name][name] != reference[name]:
                raise ParameterError(name, f"differs between nodes {NODES[0].name} ({reference[name]!r}) and "
                                     f"{spec.name} ({values[spec.name][name]!r}); shared values belong in the "
                                     "/** section (or --set /**.NAME=VALUE)")


def shared_values(config: RunConfig) -> Mapping[str, Any]:
    """The shared model and timing values (identical in every node by construction)."""
    return config.values["plant"]
