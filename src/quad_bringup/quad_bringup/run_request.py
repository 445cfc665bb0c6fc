"""What one run flies and how: :class:`RunRequest`, the input of the run API (quad_bringup.run_api).

``quad run`` builds one from its command line; ``quad compare`` (and any study or script) builds them
directly. The request knows how to load its validated configuration; flying it is the run API's job.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from quad_bringup.distribution import load_member_config
from quad_bringup.graph_config import RunConfig, load_run_config, parameter_file_layer
from quad_bringup.live import DEFAULT_PORT, DEFAULT_RATE_HZ

DEFAULT_RUNS_DIR = "runs"  # relative to the working directory, as `ros2 bag record` does


@dataclass(frozen=True)
class RunRequest:
    """One run: the fields of ``quad run``'s options of the same names (``overrides``: ``--set``,
    ``duration_s``: ``--duration``)."""

    scenario: str = "paper"
    member: int | None = None  # with a scenario distribution as ``scenario``: its member N
    scheme: str | None = None
    params: tuple[str, ...] = ()  # ROS parameter files on top of the scenario, in order
    overrides: tuple[str, ...] = ()  # NODE.PARAM=VALUE, parsed as YAML
    duration_s: float | None = None
    run_id: str | None = None
    runs_dir: str = DEFAULT_RUNS_DIR
    in_process: bool = False  # the in-process oracle, not the DDS graph
    realtime: bool = False
    layout: str | None = None
    compose: bool = False
    priority: int | None = None
    network: bool = False
    live: bool = False
    live_port: int = DEFAULT_PORT
    live_rate: float = DEFAULT_RATE_HZ
    quiet: bool = False

    def all_overrides(self) -> list[str]:
        """``overrides`` and then the duration, an override like any other (so params.yaml states it)."""
        return [*self.overrides, *([] if self.duration_s is None else [f"plant.duration_s={self.duration_s!r}"])]

    def load_config(self, extra_overrides=()) -> RunConfig:
        """The validated configuration this run flies: scenario (or distribution member), ``params`` files
        in order, the scheme's preset, the overrides, then ``extra_overrides`` (what launch options such as
        ``layout`` stand for)."""
        layers = tuple(parameter_file_layer(p) for p in self.params)
        overrides = [*self.all_overrides(), *extra_overrides]
        if self.member is not None:
            return load_member_config(self.scenario, self.member, overrides, scheme=self.scheme, layers=layers)
        return load_run_config(self.scenario, overrides, scheme=self.scheme, layers=layers)


@dataclass(frozen=True)
class RunOutcome:
    """What a run left: ``run_dir``, where it wrote its files (None when it was stopped before it made
    one), and ``exit_code``, run_status's (README, "Exit codes")."""

    run_dir: Path | None
    exit_code: int
