"""The plant node's own parameters, and builders from validated values to plant objects.

The nominal vehicle (``model.*``) and the cascade timing (``timing.*``) are shared by every node and live
in quad_common.shared_params; the plant validates ``PLANT_NODE_SCHEMA`` = shared + its own. The TRUE
vehicle the plant integrates is the nominal one scaled by ``uncertainty.*`` (the paper's "dynamic
uncertainties"); the controllers keep the nominal model.
"""

from __future__ import annotations

import math

import numpy as np

from quad_common.mathops import SCALAR
from quad_common.params import Param, ParamSchema
from quad_common.shared_params import SHARED_SCHEMA, STALL_REPORT_FRACTION, model_from_params
from quad_common.validation import MAX_POSITION_M, MAX_RATE_RAD_S, MAX_SPEED_M_S
from quad_plant.disturbances import Disturbance
from quad_plant.dynamics import STATE_NAMES, PlantLimits, QuadrotorPlant
from quad_plant.rotorpy_plant import INTEGRATORS, MIN_MOTOR_TIME_CONSTANT_S, RotorPyPlant
from quad_plant.sensor_noise import SensorNoise

#: plant.dynamics: who integrates the vehicle (docs/plant-models.md).
DYNAMICS = ("paper", "rotorpy")


def _band_ordered(values):
    lo, hi = values["gust.band_hz"]
    if not lo < hi:
        return "gust.band_hz", f"must be [low, high] with low < high, got {values['gust.band_hz']!r}"
    return None


def _limits_within_plausibility(values):
    """The controllers reject a state beyond quad_common.validation's bounds; the plant must end a run
    before its state gets there."""
    for name, bound in (("limits.max_abs_position_m", MAX_POSITION_M), ("limits.max_speed_m_s", MAX_SPEED_M_S),
                        ("limits.max_rate_rad_s", MAX_RATE_RAD_S)):
        if values[name] >= bound:
            return name, (f"must be below the controllers' plausibility bound {bound:g} "
                          f"(quad_common.validation), got {values[name]!r}")
    return None


def _failsafe_after_stall_report(values):
    """The plant names the lost node from the stall reports (``waiting``) the others send after
    STALL_REPORT_FRACTION of graph.input_timeout_s: its deadline must leave time for them."""
    if "graph.input_timeout_s" not in values:
        return None  # PLANT_SCHEMA on its own; checked with the shared values (node, run config)
    report_s = STALL_REPORT_FRACTION * values["graph.input_timeout_s"]
    if values["failsafe.deadline_s"] <= report_s:
        got = values["failsafe.deadline_s"]
        return "failsafe.deadline_s", (f"must exceed the nodes' stall report time ({STALL_REPORT_FRACTION} x "
                                       f"graph.input_timeout_s = {report_s:g} s), got {got!r}")
    return None


def _rotorpy_vehicle(values):
    """RotorPy takes one rotor-drag factor for body x and y, and a motor lag of 0 or >= 1 ms."""
    if values["dynamics"] != "rotorpy":
        return None
    tau = values["rotor.time_constant_s"]
    if 0.0 < tau < MIN_MOTOR_TIME_CONSTANT_S:
        return "rotor.time_constant_s", (f"'rotorpy' needs 0 (instantaneous rotors) or >= "
                                         f"{MIN_MOTOR_TIME_CONSTANT_S} s (RotorPy's explicit solver would need "
                                         f"many steps per tick), got {tau!r}")
    if "model.drag_x" in values and values["model.drag_x"] != values["model.drag_y"]:
        return "dynamics", ("'rotorpy' needs model.drag_x == model.drag_y (RotorPy's rotor drag k_d acts alike "
                            f"on body x and y), got {values['model.drag_x']!r} and {values['model.drag_y']!r}")
    return None


_AXES = "x, y, z [m/s^2], phi, theta, psi [rad/s^2]"

# Sensor noise (quad_plant.sensor_noise): (parameter stem, SensorNoise group, what, unit, largest |value|).
# The bounds keep a noisy message far inside the nodes' plausibility bounds (quad_common.validation).
NOISE_CHANNELS = (
    ("odometry.position", "position", "odometry position (world x, y, z)", "m", 10.0),
    ("odometry.attitude", "attitude", "odometry attitude (rotation about world x, y, z)", "rad", 0.5),
    ("odometry.velocity", "velocity", "odometry velocity (body x, y, z)", "m/s", 10.0),
    ("odometry.rate", "rate", "odometry body rates (p, q, r)", "rad/s", 10.0),
    ("imu.orientation", "imu_orientation", "IMU orientation (rotation about world x, y, z)", "rad", 0.5),
    ("imu.angular_velocity", "imu_angular_velocity", "IMU angular velocity (p, q, r)", "rad/s", 10.0),
    ("imu.linear_acceleration", "imu_linear_acceleration", "IMU specific force (body x, y, z)", "m/s^2", 100.0),
)
_UNIT_SUFFIX = {"m": "m", "rad": "rad", "m/s": "m_s", "rad/s": "rad_s", "m/s^2": "m_s2"}


def _noise_params():
    out = [Param("noise.seed", int, "seed of the sensor noise (counter-based: the draw of a tick and channel "
                 "depends only on the seed, the tick and the channel)", low=0)]
    for stem, _, what, unit, bound in NOISE_CHANNELS:
        suffix = _UNIT_SUFFIX[unit]
        out.append(Param(f"noise.{stem}_std_{suffix}", list, f"white noise std of the {what} [{unit}], per tick "
                         "(0: none; the message's covariance carries std^2)", low=0.0, high=bound, length=3))
        out.append(Param(f"noise.{stem}_bias_{suffix}", list, f"constant bias of the {what} [{unit}]",
                         low=-bound, high=bound, length=3))
    return tuple(out)

PLANT_SCHEMA = ParamSchema(
    (
        Param("duration_s", float, "simulated duration of a run [s]", low=0.0, low_open=True),
        Param("physics_substeps", int, "fixed RK4 steps per plant tick (inputs held over the tick); "
              "rotorpy: RotorPy steps per tick",
              low=1, high=10000),
        Param("dynamics", str, "who integrates the vehicle: 'paper' (eqs 1-8, RK4) or 'rotorpy' (RotorPy's "
              "Multirotor with this vehicle's parameters and rotor drag; docs/plant-models.md)",
              choices=DYNAMICS),
        Param("rotor.time_constant_s", float, "first-order rotor-speed lag tau [s]: w_i' = (w_cmd_i - w_i) / tau, "
              "w_cmd_i clipped to [0, model.rotor_speed_max]; 0 = instantaneous rotors (the paper's); rotorpy: "
              f"RotorPy's motor time constant tau_m, 0 or >= {MIN_MOTOR_TIME_CONSTANT_S}",
              low=0.0, high=10.0),
        Param("rotorpy.aero", bool, "rotorpy: RotorPy's rotor drag and inflow (k_d, k_z from model.drag_x, "
              "model.drag_z at hover speed) on"),
        Param("rotorpy.integrator", str, "rotorpy: scipy solve_ivp method of RotorPy's step", choices=INTEGRATORS),
        Param("rotorpy.rtol", float, "rotorpy: relative tolerance of the integrator", low=0.0, high=1.0,
              low_open=True, high_open=True),
        Param("rotorpy.atol", float, "rotorpy: absolute tolerance of the integrator", low=0.0, low_open=True),
        Param("initial_state", list, "initial state " + ", ".join(STATE_NAMES) +
              " (world ENU m, m/s; ZYX Euler rad, rad/s)", length=len(STATE_NAMES)),
        Param("uncertainty.mass_scale", float, "true mass = nominal model.mass x this",
              low=0.0, high=10.0, low_open=True),
        Param("uncertainty.inertia_scale", float, "true Ix, Iy, Iz = nominal x this",
              low=0.0, high=10.0, low_open=True),
        Param("uncertainty.drag_scale", float, "true drag factors K_a* = nominal x this",
              low=0.0, high=10.0, low_open=True),
        Param("disturbance.amplitude", list, f"A_i of D_i = A_i sin(w_i t + phase_i), axes {_AXES}",
              length=6),
        Param("disturbance.frequency_rad_s", list, "w_i of the disturbance sinusoids [rad/s]",
              low=0.0, length=6),
        Param("disturbance.phase_rad", list, "phase_i of the disturbance sinusoids [rad]", length=6),
        Param("gust.rms", list, f"RMS of the random gust added to D_i, axes {_AXES} (0: off)",
              low=0.0, length=6),
        Param("gust.seed", int, "seed of the gust's frequencies and phases", low=0),
        Param("gust.components", int, "number K of sinusoids in each axis's gust", low=1, high=1000),
        Param("gust.band_hz", list, "[low, high] frequency band of the gust components [Hz]",
              low=0.0, length=2),
        Param("limits.max_tilt_rad", float, "failure: tilt acos(cos phi cos theta) beyond this [rad]",
              low=0.0, high=math.pi, low_open=True),
        Param("limits.max_abs_position_m", float, "failure: |x|, |y| or |z| beyond this [m]",
              low=0.0, low_open=True),
        Param("limits.max_rate_rad_s", float, "failure: an Euler-angle rate beyond this [rad/s]",
              low=0.0, low_open=True),
        Param("limits.max_speed_m_s", float, "failure: speed |v| beyond this [m/s]",
              low=0.0, low_open=True),
        Param("failsafe.deadline_s", float, "wall clock: once running, no command for the awaited tick within "
              "this starts the failsafe (then the plant ticks on its own at the tick rate) [s]",
              low=0.0, low_open=True),
        Param("failsafe.realtime_deadline_s", float, "wall clock, real-time mode only: no new command within "
              "this starts the failsafe. Short, unlike failsafe.deadline_s: in real time the vehicle keeps "
              "flying on the stale command while the plant waits [s]", low=0.0, low_open=True),
        Param("failsafe.hold_s", float, "failsafe phase 1: hold the last good command for this much "
              "simulation time [s]", low=0.0),
        Param("failsafe.hover_s", float, "failsafe phase 2: level-hover thrust m g (nominal model) with zero "
              "torques for this much simulation time, then end the run with status node_lost [s]", low=0.0),
    ) + _noise_params(),
    (_band_ordered, _limits_within_plausibility, _failsafe_after_stall_report, _rotorpy_vehicle),
)

#: Everything the plant node validates: the shared model.* and timing.* plus its own.
PLANT_NODE_SCHEMA = SHARED_SCHEMA + PLANT_SCHEMA


def true_params_from_params(values):
    """The plant's true vehicle: the nominal shared model scaled by ``uncertainty.*``."""
    return model_from_params(values).scaled(
        mass_scale=values["uncertainty.mass_scale"],
        inertia_scale=values["uncertainty.inertia_scale"],
        drag_scale=values["uncertainty.drag_scale"],
    )


def disturbance_from_params(values, batch_size: int | None = None, gust_member: int = 0) -> Disturbance:
    """The disturbance of ``disturbance.*`` and ``gust.*`` (B independent gusts with ``batch_size``)."""
    return Disturbance(
        amplitude=values["disturbance.amplitude"],
        frequency_rad_s=values["disturbance.frequency_rad_s"],
        phase_rad=values["disturbance.phase_rad"],
        gust_rms=values["gust.rms"],
        gust_seed=values["gust.seed"],
        gust_components=values["gust.components"],
        gust_band_hz=tuple(values["gust.band_hz"]),
        batch_size=batch_size,
        gust_member=gust_member,
    )


def noise_from_params(values) -> SensorNoise:
    """The sensor noise of ``noise.*`` (inactive when every std and bias is 0)."""
    groups = {}
    for stem, group, _, unit, _ in NOISE_CHANNELS:
        suffix = _UNIT_SUFFIX[unit]
        groups[f"{group}_std"] = values[f"noise.{stem}_std_{suffix}"]
        groups[f"{group}_bias"] = values[f"noise.{stem}_bias_{suffix}"]
    return SensorNoise.from_groups(values["noise.seed"], **groups)


def limits_from_params(values) -> PlantLimits:
    return PlantLimits(
        max_tilt_rad=values["limits.max_tilt_rad"],
        max_abs_position_m=values["limits.max_abs_position_m"],
        max_rate_rad_s=values["limits.max_rate_rad_s"],
        max_speed_m_s=values["limits.max_speed_m_s"],
    )


def plant_from_params(values, ops=SCALAR, batch_size: int | None = None, gust_member: int = 0):
    """The plant that ``dynamics`` names, reset to ``initial_state``, from validated PLANT_NODE_SCHEMA values:
    a QuadrotorPlant (paper) or a RotorPyPlant (rotorpy, scalar backend only).

    With ``ops=ARRAY`` and ``batch_size=B`` every member starts from ``initial_state`` and draws its own
    gust (members ``gust_member`` .. + B - 1); values may also hold arrays of shape (B,) (e.g. per-member
    ``uncertainty.*`` scales) that pass through unchanged."""
    if batch_size is not None and ops.name != "array":
        raise ValueError("a batch needs the ARRAY backend")
    disturbance = disturbance_from_params(values, batch_size=batch_size, gust_member=gust_member)
    if values["dynamics"] == "rotorpy":
        if ops.name != "scalar":
            raise ValueError("plant.dynamics 'rotorpy' flies one vehicle at a time: the batch simulator steps "
                             "the paper model only (RotorPy's batched vehicle runs on PyTorch; "
                             "docs/plant-models.md)")
        plant = RotorPyPlant(
            true_params_from_params(values),
            disturbance,
            motor_time_constant=values["rotor.time_constant_s"],
            aero=values["rotorpy.aero"],
            integrator=values["rotorpy.integrator"],
            rtol=values["rotorpy.rtol"],
            atol=values["rotorpy.atol"],
            substeps=values["physics_substeps"],
        )
    else:
        plant = QuadrotorPlant(
            true_params_from_params(values),
            disturbance,
            ops=ops,
            substeps=values["physics_substeps"],
            time_constant=values["rotor.time_constant_s"],
        )
    state0 = values["initial_state"]
    if batch_size is not None:
        state0 = [np.full(batch_size, float(v)) for v in state0]
    plant.reset(state0)
    return plant
