"""Process layouts: which of the run's nodes share an OS process (``graph.layout``, ``quad run --layout``).

A layout is a set of **groups**, each one OS process: a group of one node runs that node's own entry point
(``python -m quad_plant.plant_node``, the recorder's ``quad_recording.recorder_node``), a group of several
runs :mod:`quad_bringup.container` with those nodes as its components (one rclpy context, one
EventsExecutor), as ``rclcpp_components``' container does for C++ nodes. Every layout runs the same nodes
with the same topics, QoS, handshake and bag; only the transport between nodes of one process changes.

Shipped layouts (:data:`PRESETS`):

* ``per-node``: every node and the recorder in a process of its own (the default);
* ``composed``: everything in one process (``quad run --compose``), named ``container``;
* ``loops``: the cascade's loops: ``io`` (plant + recorder: the plant's six tick topics stay in the process
  that records them), ``inner`` (observer + attitude: the inner loop, every tick), ``outer`` (reference,
  altitude, position, scene: every outer tick);
* ``vehicle``: two processes, ``vehicle`` (plant + recorder) and ``controllers`` (the rest): the split
  of a vehicle whose controllers run on a companion computer.

A layout file (YAML) names its own groups, and optionally the hosts they run on
(:mod:`quad_bringup.hosts`)::

    groups:                       # process name -> its nodes
      io: [plant, recorder]
      control: [reference, altitude_controller, position_controller, disturbance_observer,
                attitude_controller, scene]
    hosts:                        # optional: where each group runs (Linux network namespaces)
      vehicle: {netns: quad_vehicle, address: 10.77.0.1, groups: [io]}
      companion: {netns: quad_companion, address: 10.77.0.2, groups: [control]}

Every node of the run is in exactly one group; a node in no group, in two, or unknown is refused, naming
it, as a parameter error of ``graph.layout`` (nothing starts).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from quad_common.params import ParameterError, load_yaml, yaml_error_text
from quad_common.shared_params import GRAPH_NODE_NAMES

RECORDER = "recorder"
#: The process name of the one-process layout (what ``--compose`` called it before layouts existed).
CONTAINER = "container"
_CONTROLLERS = ("reference", "altitude_controller", "position_controller", "disturbance_observer",
                "attitude_controller", "scene")
PRESETS: dict[str, dict[str, tuple[str, ...]]] = {
    "per-node": {name: (name,) for name in GRAPH_NODE_NAMES},
    "composed": {CONTAINER: GRAPH_NODE_NAMES},
    "loops": {"io": ("plant", RECORDER), "inner": ("disturbance_observer", "attitude_controller"),
              "outer": ("reference", "altitude_controller", "position_controller", "scene")},
    "vehicle": {"vehicle": ("plant", RECORDER), "controllers": _CONTROLLERS},
}
DEFAULT_LAYOUT = "per-node"
_PROCESS_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}$")
PARAM = "graph.layout"


@dataclass(frozen=True)
class Layout:
    """Processes (group name -> its nodes, in the order of GRAPH_NODE_NAMES) and, from a layout file with
    ``hosts``, where each runs (:class:`quad_bringup.hosts.Hosts`, else None: this host)."""

    name: str  # a preset's name or the file's path
    groups: dict[str, tuple[str, ...]]
    hosts: object | None = field(default=None, compare=False)

    def process_of(self, node: str) -> str:
        return next(group for group, nodes in self.groups.items() if node in nodes)

    @property
    def composed(self) -> bool:
        """Everything in one process (and so, in one container)."""
        return len(self.groups) == 1

    def graph_processes(self) -> list[str]:
        """The processes stopped first (every group without the recorder), in start order."""
        return [g for g in self.groups if RECORDER not in self.groups[g]]

    def describe(self) -> dict:
        """For metrics.json: the layout's name and its processes."""
        out = {"name": self.name, "processes": {g: list(nodes) for g, nodes in self.groups.items()}}
        if self.hosts is not None:
            out["hosts"] = self.hosts.describe()
        return out


def load_layout(value: str, source: str | None = None) -> Layout:
    """The layout ``value`` names: a preset (:data:`PRESETS`) or a YAML file (``.yaml``/``.yml``).

    Raises:
        ParameterError (of ``graph.layout``): an unknown preset, a file that cannot be read, or groups that
            do not place every node exactly once.
    """
    if value in PRESETS:
        return Layout(value, dict(PRESETS[value]))
    path = Path(value)
    if path.suffix not in (".yaml", ".yml"):
        raise ParameterError(PARAM, f"unknown layout {value!r}: a shipped one ({', '.join(PRESETS)}) or a YAML "
                             "file (.yaml)", source=source)
    try:
        data = load_yaml(path.read_text())
    except OSError as err:
        raise ParameterError(PARAM, f"cannot read the layout file {path}: {err.strerror}", source=source) from None
    except yaml.YAMLError as err:
        raise ParameterError(PARAM, f"the layout file is not valid YAML: {yaml_error_text(err)}",
                             source=str(path)) from None
    if not isinstance(data, dict) or not isinstance(data.get("groups"), dict) or not data["groups"]:
        raise ParameterError(PARAM, "a layout file maps 'groups' to {process name: [nodes]}", source=str(path))
    unknown_keys = set(data) - {"groups", "hosts"}
    if unknown_keys:
        raise ParameterError(PARAM, f"unknown key(s) {sorted(unknown_keys)} (known: groups, hosts)", source=str(path))
    groups = {}
    for group, nodes in data["groups"].items():
        if not isinstance(nodes, list) or not nodes or not all(isinstance(n, str) for n in nodes):
            raise ParameterError(PARAM, f"group {group!r} must list one or more node names", source=str(path))
        groups[str(group)] = tuple(nodes)
    layout = Layout(str(path), check_groups(groups, str(path)))
    if "hosts" in data:
        from quad_bringup.hosts import parse_hosts

        layout = Layout(layout.name, layout.groups, parse_hosts(data["hosts"], layout.groups, str(path)))
    return layout


def check_groups(groups: dict[str, tuple[str, ...]], source: str | None) -> dict[str, tuple[str, ...]]:
    """``groups`` with each group's nodes in the table's order; every node of the run placed exactly once."""
    placed: dict[str, str] = {}
    for group, nodes in groups.items():
        if not _PROCESS_NAME.match(group):
            raise ParameterError(PARAM, f"group name {group!r} is no process name (letters, digits, _ . -)",
                                 source=source)
        if group in GRAPH_NODE_NAMES and nodes != (group,):
            raise ParameterError(PARAM, f"group {group!r} bears the name of a node but holds {list(nodes)} (a "
                                 "node's name is for the group of that node alone)", source=source)
        for node in nodes:
            if node not in GRAPH_NODE_NAMES:
                raise ParameterError(PARAM, f"unknown node {node!r} in group {group!r} (known: "
                                     f"{', '.join(GRAPH_NODE_NAMES)})", source=source)
            if node in placed:
                where = f"twice in group {group!r}" if placed[node] == group else \
                    f"in two groups, {placed[node]!r} and {group!r}"
                raise ParameterError(PARAM, f"node {node!r} is {where}", source=source)
            placed[node] = group
    missing = [n for n in GRAPH_NODE_NAMES if n not in placed]
    if missing:
        raise ParameterError(PARAM, f"node(s) {', '.join(missing)} in no group: every node of the run must be in "
                             "one", source=source)
    return {group: tuple(n for n in GRAPH_NODE_NAMES if n in nodes) for group, nodes in groups.items()}
