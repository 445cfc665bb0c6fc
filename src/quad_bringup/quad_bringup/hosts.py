"""Runs split over hosts: the ``hosts`` of a layout file (quad_bringup.layouts), as Linux network namespaces.

A layout file may say where each of its groups runs::

    hosts:
      vehicle: {netns: quad_vehicle, address: 10.77.0.1, groups: [io]}
      companion: {netns: quad_companion, address: 10.77.0.2, groups: [control]}

Each host is a network namespace of this machine (``ip netns add``; two namespaces joined by a veth pair
stand for two machines on one link) and the IPv4 address its DDS traffic uses. ``quad run`` starts each
group's process inside its host's namespace (``ip netns exec``; root, or CAP_SYS_ADMIN, is needed) with a
DDS profile of that host (:func:`quad_bringup.dds.host_profile_xml`): UDP only (no shared memory, which
would cross the namespaces unseen), bound to the host's address, unicast discovery to the named peers (every
host's address), no multicast. Everything else is as on one host: the same lockstep, topics, QoS, bag
(the recorder writes into the run directory, which every namespace sees) and results.

Every group must be on exactly one host. Before anything starts, quad run checks that ``ip`` exists, that
it may enter namespaces, that each namespace exists and holds its address; a host whose nodes never connect
is named, with those nodes, when the start-up deadline (``graph.startup_timeout_s``) ends the run
(:func:`explain_startup`).

Not built: hosts that are other machines (one ``quad run`` starts every process here; another machine would
need a ``quad run --join`` of its own, and a run directory it can write to).
"""

from __future__ import annotations

import ipaddress
import os
import shutil
import subprocess
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from quad_common.errors import LaunchError
from quad_common.params import ParameterError

PARAM = "graph.layout"
NETNS_DIR = Path("/run/netns")  # where `ip netns add` puts its namespaces


@dataclass(frozen=True)
class Host:
    name: str
    netns: str
    address: str
    groups: tuple[str, ...]


@dataclass(frozen=True)
class Hosts:
    by_name: dict[str, Host]

    def of_group(self, group: str) -> Host:
        return next(h for h in self.by_name.values() if group in h.groups)

    @property
    def addresses(self) -> list[str]:
        return [h.address for h in self.by_name.values()]

    def describe(self) -> dict:
        return {h.name: {"netns": h.netns, "address": h.address, "groups": list(h.groups)}
                for h in self.by_name.values()}


def parse_hosts(data, groups: dict[str, tuple[str, ...]], source: str) -> Hosts:
    """The ``hosts`` section of a layout file; every group on exactly one host, addresses distinct."""
    if not isinstance(data, dict) or not data:
        raise ParameterError(PARAM, "'hosts' maps host names to {netns, address, groups}", source=source)
    hosts, placed, addresses = {}, {}, {}
    for name, entry in data.items():
        if not isinstance(entry, dict) or set(entry) != {"netns", "address", "groups"}:
            raise ParameterError(PARAM, f"host {name!r} needs exactly netns, address and groups", source=source)
        try:
            address = str(ipaddress.IPv4Address(str(entry["address"])))
        except ValueError:
            raise ParameterError(PARAM, f"host {name!r}: address {entry['address']!r} is no IPv4 address",
                                 source=source) from None
        if address in addresses:
            raise ParameterError(PARAM, f"hosts {addresses[address]!r} and {name!r} share address {address}",
                                 source=source)
        addresses[address] = name
        host_groups = entry["groups"]
        if not isinstance(host_groups, list) or not host_groups:
            raise ParameterError(PARAM, f"host {name!r} must list one or more groups", source=source)
        for group in host_groups:
            if group not in groups:
                raise ParameterError(PARAM, f"host {name!r} names unknown group {group!r} (groups: "
                                     f"{', '.join(groups)})", source=source)
            if group in placed:
                raise ParameterError(PARAM, f"group {group!r} is on two hosts, {placed[group]!r} and {name!r}",
                                     source=source)
            placed[group] = name
        hosts[str(name)] = Host(str(name), str(entry["netns"]), address, tuple(host_groups))
    missing = [g for g in groups if g not in placed]
    if missing:
        raise ParameterError(PARAM, f"group(s) {', '.join(missing)} on no host: with hosts, every group needs one",
                             source=source)
    return Hosts(hosts)


def check_hosts(hosts: Hosts) -> None:
    """Before anything starts: ``ip`` exists, namespaces may be entered, each exists and holds its address.

    Raises:
        LaunchError: naming the host and what is missing.
    """
    ip = shutil.which("ip")
    if ip is None:
        raise LaunchError("a layout with hosts runs them in network namespaces, and 'ip' (iproute2) is not "
                          "installed")
    if os.geteuid() != 0:
        raise LaunchError("a layout with hosts enters network namespaces (ip netns exec), which needs root")
    for host in hosts.by_name.values():
        if not (NETNS_DIR / host.netns).exists():
            raise LaunchError(f"host {host.name}: network namespace {host.netns!r} does not exist (ip netns list; "
                              f"create it with ip netns add {host.netns})")
        shown = subprocess.run([ip, "-n", host.netns, "-o", "-4", "addr", "show"], capture_output=True, text=True,
                               timeout=10)
        if shown.returncode != 0:
            raise LaunchError(f"host {host.name}: cannot list the addresses of network namespace {host.netns!r}: "
                              f"{shown.stderr.strip()}")
        if f" {host.address}/" not in shown.stdout:
            raise LaunchError(f"host {host.name}: address {host.address} is on no interface of network namespace "
                              f"{host.netns!r}")


def netns_prefix(host: Host) -> list[str]:
    """The command prefix that runs a process on ``host``."""
    return [shutil.which("ip") or "ip", "netns", "exec", host.netns]


def explain_startup(layout, summaries: dict, timeout_s: float) -> str | None:
    """A run that never started: the hosts whose nodes never connected, each with those nodes; None if the
    layout has no hosts or every node connected. A node is unconnected when the plant lists it as not ready
    (``not_ready`` in its summary) or it timed out at start-up itself."""
    hosts = layout.hosts
    if hosts is None:
        return None
    plant = summaries.get("plant") or {}
    unready = set(plant.get("not_ready") or ())
    unready |= {n for n, s in summaries.items() if s and s.get("status") == "startup_timeout" and n != "plant"}
    plant_host = hosts.of_group(layout.process_of("plant"))
    lines = []
    for host in hosts.by_name.values():
        if host is plant_host:
            continue
        nodes = [n for g in host.groups for n in layout.groups[g] if n in unready]
        if nodes:
            lines.append(f"host {host.name} (netns {host.netns}, {host.address}) did not answer the plant's host "
                         f"{plant_host.name} ({plant_host.address}) within {timeout_s:g} s: {', '.join(nodes)} "
                         "were to run there")
    return "; ".join(lines) or None


@contextmanager
def veth_namespaces(tag: str, names=("vehicle", "companion"), subnet: int = 77):
    """Network namespaces ``quad<name[0]><tag>`` joined by one veth pair, each with its address
    ``10.79.<subnet>.<i+1>`` on it, for tests and benchmarks (root). Yields {host name: Host-like dict with
    netns, address, veth}; deletes the namespaces (and with them the pair) on the way out, whatever happened.

    Raises:
        LaunchError: ``ip`` missing, not root, or a step failed (what ``ip`` said).
    """
    if shutil.which("ip") is None:
        raise LaunchError("'ip' (iproute2) is not installed")
    if os.geteuid() != 0:
        raise LaunchError("creating network namespaces (ip netns add) needs root")
    hosts = {name: {"netns": f"quad{name[0]}{tag}", "address": f"10.79.{subnet}.{i + 1}", "veth": f"q{name[0]}{tag}"}
             for i, name in enumerate(names)}

    def ip(*args: str) -> None:
        done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
        if done.returncode != 0:
            raise LaunchError(f"ip {' '.join(args)}: {done.stderr.strip()}")

    try:
        for host in hosts.values():
            ip("netns", "add", host["netns"])
        first, second = hosts.values()
        ip("link", "add", first["veth"], "type", "veth", "peer", "name", second["veth"])
        for host in hosts.values():
            ip("link", "set", host["veth"], "netns", host["netns"])
            ip("-n", host["netns"], "addr", "add", f"{host['address']}/24", "dev", host["veth"])
            ip("-n", host["netns"], "link", "set", host["veth"], "up")
            ip("-n", host["netns"], "link", "set", "lo", "up")
        yield hosts
    finally:
        for host in hosts.values():
            subprocess.run(["ip", "netns", "del", host["netns"]], capture_output=True, timeout=10)


def hosts_layout_yaml(hosts: dict, groups: dict[str, list[str]], placement: dict[str, list[str]]) -> str:
    """A layout file's text: ``groups`` (process -> nodes) on ``hosts`` (from :func:`veth_namespaces`),
    ``placement`` saying which groups each host runs."""
    lines = ["groups:"] + [f"  {g}: [{', '.join(nodes)}]" for g, nodes in groups.items()] + ["hosts:"]
    lines += [f"  {name}: {{netns: {h['netns']}, address: {h['address']}, groups: [{', '.join(placement[name])}]}}"
              for name, h in hosts.items()]
    return "\n".join(lines) + "\n"
