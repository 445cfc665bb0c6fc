"""The reference node's parameters (REFERENCE_SCHEMA) and the builder of its trajectory.

``trajectory.type`` chooses the trajectory; each type has its own parameters, all declared (so a run's
params.yaml states every value) and checked only while their type is chosen (so the type can be set
last, after its parameters, when overrides are validated one at a time):

| type | parameters | module |
|---|---|---|
| ``steps_sine`` (the paper's) | ``x.*``, ``y.*``, ``z.*``, ``psi.*``, ``prefilter.*`` | quad_reference.trajectory |
| ``circle`` | ``circle.*`` | quad_reference.periodic |
| ``lissajous`` (figure-8) | ``lissajous.*`` | quad_reference.periodic |
| ``waypoints`` | ``waypoints.*`` (timed points, minimum snap or minimum jerk) | quad_reference.polynomial |
| ``csv`` | ``csv.*`` (a file of t, x, y, z, psi rows, interpolated) | quad_reference.samples_file, polynomial |

Whether the vehicle can fly a trajectory (its tilt, thrust and the plant's limits) depends on other
nodes' parameters: that rule belongs to the run configuration (quad_reference.feasibility, called by
quad_bringup.graph_config).
"""

from __future__ import annotations

from quad_common.params import Param, ParameterError, ParamSchema
from quad_reference.axes import Trajectory
from quad_reference.periodic import Circle, Lissajous
from quad_reference.polynomial import METHODS, TimedTrajectory, strictly_increasing_error
from quad_reference.samples_file import SamplesFileError, read_samples
from quad_reference.trajectory import AXIS_NAMES, AxisReference, ReferenceTrajectory

TRAJECTORY_TYPES = ("steps_sine", "circle", "lissajous", "waypoints", "csv")
_XYZ_PSI = "(x, y, z [m], psi [rad])"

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


def _when(kind: str, check):
    """A check of one type's parameters, applied only while that type is chosen."""
    return lambda v: check(v) if v["trajectory.type"] == kind else None


def _waypoints_check(v):
    problem = strictly_increasing_error(v["waypoints.time_s"])
    if problem is not None:
        return "waypoints.time_s", problem
    for a in AXIS_NAMES:
        if len(v[f"waypoints.{a}"]) != len(v["waypoints.time_s"]):
            return f"waypoints.{a}", (f"must have one value per entry of 'waypoints.time_s' "
                                      f"({len(v[f'waypoints.{a}'])} != {len(v['waypoints.time_s'])})")
    return None


def _csv_check(v):
    if not v["csv.file"]:
        return "csv.file", "must name a CSV file of t, x, y, z, psi rows when trajectory.type is csv"
    try:
        read_samples(v["csv.file"])
    except SamplesFileError as err:
        return "csv.file", str(err)
    return None


_TYPE_PARAMS = (
    Param("trajectory.type", str, "the reference: " + ", ".join(TRAJECTORY_TYPES) +
          " (docs/trajectories.md)", choices=TRAJECTORY_TYPES),
    Param("circle.center", list, "circle: centre (x, y, z) [m]", length=3),
    Param("circle.radius_m", float, "circle: radius [m]", low=0.0, low_open=True),
    Param("circle.angular_rate_rad_s", float, "circle: angular rate of the angle theta = rate t + phase "
          "[rad/s] (> 0 counter-clockwise seen from above)"),
    Param("circle.phase_rad", float, "circle: angle theta at t = 0 [rad] (x = c_x + r cos theta)"),
    Param("circle.yaw_rad", float, "circle: constant psi_d [rad]"),
    Param("lissajous.center", list, f"Lissajous: offset c per axis {_XYZ_PSI}", length=4),
    Param("lissajous.amplitude", list, f"Lissajous: amplitude A per axis {_XYZ_PSI}", length=4),
    Param("lissajous.base_frequency_rad_s", float, "Lissajous: base frequency w [rad/s]", low=0.0),
    Param("lissajous.frequency_ratio", list, "Lissajous: frequency ratio n per axis (axis a: n_a w); whole "
          "numbers close the curve (figure-8: 1, 2 on x, y)", low=0.0, length=4),
    Param("lissajous.phase_rad", list, "Lissajous: phase per axis [rad]", length=4),
    Param("waypoints.time_s", list, "waypoints: times [s], strictly increasing, at least 2"),
    *(Param(f"waypoints.{a}", list, f"waypoints: {a} at each time [{'rad' if a == 'psi' else 'm'}]")
      for a in AXIS_NAMES),
    Param("waypoints.method", str, "waypoints: the spline through them", choices=tuple(METHODS)),
    Param("csv.file", str, "csv: path of a file of t, x, y, z, psi rows (quad run makes it absolute)"),
    Param("csv.method", str, "csv: the spline through its rows", choices=tuple(METHODS)),
)

REFERENCE_SCHEMA = ParamSchema(
    tuple(p for a in AXIS_NAMES for p in _axis_params(a))
    + (Param("prefilter.natural_frequency_rad_s", float,
             "natural frequency w of the critically damped 2nd-order prefilter on the steps [rad/s]",
             low=0.0, low_open=True),)
    + _TYPE_PARAMS,
    tuple(_when("steps_sine", _steps_check(a)) for a in AXIS_NAMES)
    + (_when("waypoints", _waypoints_check), _when("csv", _csv_check)),
)


def reference_from_params(values) -> Trajectory:
    """The trajectory of validated REFERENCE_SCHEMA values (the type ``trajectory.type`` names)."""
    kind = values["trajectory.type"]
    if kind == "circle":
        return Circle(values["circle.center"], values["circle.radius_m"], values["circle.angular_rate_rad_s"],
                      values["circle.phase_rad"], values["circle.yaw_rad"])
    if kind == "lissajous":
        return Lissajous(values["lissajous.center"], values["lissajous.amplitude"],
                         values["lissajous.base_frequency_rad_s"], values["lissajous.frequency_ratio"],
                         values["lissajous.phase_rad"])
    if kind == "waypoints":
        points = list(zip(*(values[f"waypoints.{a}"] for a in AXIS_NAMES)))
        return TimedTrajectory(values["waypoints.time_s"], points, values["waypoints.method"])
    if kind == "csv":
        try:
            times, points = read_samples(values["csv.file"])
        except SamplesFileError as err:  # changed since it was validated
            raise ParameterError("csv.file", str(err), node="reference") from None
        return TimedTrajectory(times, points, values["csv.method"])
    return steps_sine_from_params(values)


def steps_sine_from_params(values) -> ReferenceTrajectory:
    """The paper's kind of reference (prefiltered steps + sinusoids) of REFERENCE_SCHEMA values."""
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
