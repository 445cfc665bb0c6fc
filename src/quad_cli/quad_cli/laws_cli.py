"""``quad laws [LOOP] [--law NAME]``: the laws installed for each loop (the project's and plugins'), where
each comes from (entry point and distribution) and its parameters with their shipped values, rules, units
and sources (quad_common.law_plugins, quad_common.gains). A broken plugin is reported as at start-up."""

from __future__ import annotations

from quad_common.gains import gains_schema
from quad_common.law_api import ENTRY_POINT_GROUPS
from quad_common.law_plugins import discover
from quad_common.params import ParameterError


def laws_text(loops, law: str | None = None) -> str:
    lines = []
    for loop in loops:
        plugins = [p for p in discover(loop) if law is None or p.spec.name == law]
        if not plugins:
            continue
        lines.append(f"{loop} (entry-point group {ENTRY_POINT_GROUPS[loop]}; controller:=NAME)")
        for plugin in plugins:
            spec = plugin.spec
            lines.append(f"  {spec.name}: {spec.description}")
            lines.append(f"    from {plugin.origin}")
            for p in gains_schema(spec.gains, spec.name).params:
                lines.append(f"    {p.name} = {p.default!r}  ({p.rule()}) {p.description}")
    if law is not None and not lines:
        raise ParameterError("--law", f"no law named {law!r} in {', '.join(loops)}")
    return "\n".join(lines)


def run(args) -> int:
    print(laws_text([args.loop] if args.loop else list(ENTRY_POINT_GROUPS), args.law))
    return 0


def add_commands(subparsers) -> None:
    p = subparsers.add_parser("laws", help="list the installed laws of each loop (plugins included) and their gains")
    p.add_argument("loop", nargs="?", choices=sorted(ENTRY_POINT_GROUPS), help="only this loop")
    p.add_argument("--law", default=None, help="only the law of this name")
    p.set_defaults(handler=run)
