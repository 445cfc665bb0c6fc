"""Law registries: every law a controller node offers, behind one interface per loop.

A loop (altitude, position, attitude) has several laws with the same ``update`` signature and
``reset()``. Each registers a :class:`LawSpec` (its parameter schema, under a prefix of its own name,
and a builder), so choosing a law is a lookup, not a branch (RotorPy's style), and a node can preload
every law of its loop and switch between them (ros2_control's semantics).

The node's parameters are the union of every law's schema plus ``controller``, the active law's name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from quad_common.mathops import SCALAR
from quad_common.params import Param, ParamSchema


@dataclass(frozen=True)
class LawSpec:
    name: str  # also the prefix of its parameters
    description: str
    schema: ParamSchema
    build: Callable[[Mapping[str, Any], Any], Any]  # (node parameters, ops) -> law object


class LawRegistry:
    def __init__(self, loop: str, specs: tuple[LawSpec, ...]):
        self.loop = loop
        self.specs = {s.name: s for s in specs}
        if len(self.specs) != len(specs):
            raise ValueError(f"duplicate law names in the {loop} registry")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.specs)

    @property
    def schema(self) -> ParamSchema:
        choice = Param("controller", str, f"active {self.loop} law: " +
                       "; ".join(f"{s.name} = {s.description}" for s in self.specs.values()), choices=self.names)
        schema = ParamSchema((choice,))
        for spec in self.specs.values():
            schema = schema + spec.schema
        return schema

    def build(self, values: Mapping[str, Any], ops=SCALAR, name: str | None = None):
        """The law ``name`` (default: the ``controller`` parameter) built from the node's parameters."""
        name = values["controller"] if name is None else name
        if name not in self.specs:
            raise KeyError(f"unknown {self.loop} law {name!r} (known: {', '.join(self.names)})")
        return self.specs[name].build(values, ops)

    def build_all(self, values: Mapping[str, Any], ops=SCALAR) -> dict[str, Any]:
        """Every law of the loop, preloaded (a switch then only changes which one runs)."""
        return {name: spec.build(values, ops) for name, spec in self.specs.items()}
