"""The reference node's parameters (REFERENCE_SCHEMA) and the builder of its trajectory."""

from __future__ import annotations

from quad_common.params import Param, ParamSchema
from quad_reference.trajectory import AXIS_NAMES, AxisReference, ReferenceTrajectory

_UNIT = {"x": "m", "y": "m", "z": "m", "psi": "rad"}


def _axis_params(a: str) -> tuple[Param, ...]:
    u = _UNIT[a]
    return (
        Param(f"{a}.step_times", list, f"{a}_d step times [s]: first 0.0, strictly increasing"),
        Param(f"{a}.step_values", list, f"{a}_d step values [{u}]: value i holds for t >= step_times[i]"),
        Param(f"{a}.initial", float, f"{a}_d before t = 0, where the prefilter starts at rest [{u}]"),
        Param(f"{a}.sine_amplitude", float, f"amplitude of the sinusoid added to {a}_d [{u}]"),
        Param(f"{a}.sine_frequency_rad_s", float, f"frequency of the sinusoid added to {a}_d [rad/s]", low=0.0),
        Param(f"{a}.sine_phase_rad", float, f"phase of the sinusoid added to {a}_d [rad]"),
    )


def _steps_check(a: str):
    def check(v):
        times, values = v[f"{a}.step_times"], v[f"{a}.step_values"]
        if not times:
            return f"{a}.step_times", "must have at least one entry (the value from t = 0)"
        if times[0] != 0.0:
            return f"{a}.step_times", f"must start with 0.0, got {times[0]!r}"
        for i in range(1, len(times)):
            if not times[i] > times[i - 1]:
                return f"{a}.step_times", f"must be strictly increasing, got {times!r}"
        if len(values) != len(times):
            return f"{a}.step_values", (f"must have as many entries as '{a}.step_times' "
                                        f"({len(values)} != {len(times)})")
        return None
    return check


REFERENCE_SCHEMA = ParamSchema(
    tuple(p for a in AXIS_NAMES for p in _axis_params(a))
    + (Param("prefilter.natural_frequency_rad_s", float,
             "natural frequency w of the critically damped 2nd-order prefilter on the steps [rad/s]",
             low=0.0, low_open=True),),
    tuple(_steps_check(a) for a in AXIS_NAMES),
)


def reference_from_params(values) -> ReferenceTrajectory:
    """The trajectory of validated REFERENCE_SCHEMA values."""
    axes = {
        a: AxisReference(
            step_times=tuple(values[f"{a}.step_times"]),
            step_values=tuple(values[f"{a}.step_values"]),
            initial=values[f"{a}.initial"],
            sine_amplitude=values[f"{a}.sine_amplitude"],
            sine_frequency_rad_s=values[f"{a}.sine_frequency_rad_s"],
            sine_phase_rad=values[f"{a}.sine_phase_rad"],
        )
        for a in AXIS_NAMES
    }
    return ReferenceTrajectory(**axes, natural_frequency_rad_s=values["prefilter.natural_frequency_rad_s"])
