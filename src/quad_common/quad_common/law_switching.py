"""Runtime changes of a node's law and gains (``controller:=NAME``, a gain ``set``): validated, tried and
applied at a tick boundary (quad_common.laws.LawSwitcher). Mixed into quad_common.node_support.QuadNode."""

from __future__ import annotations

from rclpy.parameter import Parameter

from quad_common.params import ParameterError, ParamSchema
from quad_common.shared_params import SHARED_SCHEMA


class LawSwitching:
    """The switching hooks: which parameters may change while running, and the switch at a tick."""

    def is_mutable(self, name: str) -> bool:
        """Which parameters may change while running: the active law's name and every law's gains."""
        if self.registry is None:
            return False
        return name == "controller" or name in self.mutable_extra or \
            any(name.startswith(law + ".") for law in self.registry.names)

    def enable_switching(self, dt: float):
        """Preload every law of the node's loop and accept validated runtime changes (``dt``: the loop's
        sample interval, for the trial of a law before it takes over)."""
        from rcl_interfaces.msg import SetParametersResult

        from quad_common.laws import LawSwitcher

        self.switcher = LawSwitcher(self.registry, SHARED_SCHEMA + self.registry_schema(), self.params, dt=dt)
        self._reverting = False

        def on_set(parameters):
            if self._reverting:  # the node itself, putting a refused switch's parameters back
                return SetParametersResult(successful=True)
            changes = {p.name: list(p.value) if isinstance(p.value, (list, tuple)) or hasattr(p.value, "typecode")
                       else p.value for p in parameters}
            refused = [n for n in changes if not self.is_mutable(n)]
            if refused:
                return SetParametersResult(successful=False, reason=f"'{refused[0]}' is read-only while running")
            if self.status is not None:
                return SetParametersResult(successful=False, reason=f"the node has ended ({self.status}): "
                                           "no change is taken")
            try:
                self.switcher.request(changes)
            except ParameterError as err:
                return SetParametersResult(successful=False, reason=str(err))
            return SetParametersResult(successful=True)

        self.add_on_set_parameters_callback(on_set)

    def registry_schema(self) -> ParamSchema:
        raise NotImplementedError

    def apply_switch(self, k: int, previous_output=None, inputs=None, align: bool = True):
        """At the tick boundary of tick k: scheduled changes, then any pending change (the law switched to
        is tried, then aligned to ``previous_output`` with this tick's ``inputs``); reports a switch.
        Returns the record of a switch that took effect, None otherwise. A refused switch (its law failed
        the trial) is reported (``switch_refused``, level error) and its parameters are put back, so
        that the node's parameters keep saying which law flies."""
        self.switcher.due(self.timing.tick_time(k))
        record = self.switcher.apply_pending(k, previous_output, inputs, align)
        if record is None:
            return None
        if "refused" in record:
            self.get_logger().error(f"switch to {record['refused']} refused: {record['reason']}")
            self.report("error", "switch_refused", time=self.timing.tick_time(k), **record)
            self._revert(sorted({name for change in record["requests"] for name in change}))
            return None
        self.params = self.switcher.values
        self.report("ok", "switch", time=self.timing.tick_time(k), **record)
        return record

    def _revert(self, names) -> None:
        self._reverting = True
        try:
            self.set_parameters([Parameter(name, value=self.switcher.values[name]) for name in names])
        finally:
            self._reverting = False
