"""The law interface of every loop: one typed input per loop, one protocol per loop, and the plugin
record a law registers with (pure: no rclpy).

Inputs are built once per sample from the state the controllers see, the reference and the held
commands (:func:`altitude_inputs`, :func:`position_inputs`, :func:`observer_inputs`; the attitude
law's inputs come from quad_attitude_ctrl.inner_loop, which owns the setpoint), by the nodes and by the
in-process oracle (quad_bringup.simulator.Cascade) alike. They are NamedTuples: typed and immutable,
and cheap enough to build every tick (the inner loop runs at 500 Hz in every node and in the oracle).
With ``ops=ARRAY`` (the Monte Carlo batch) every number is an array over members.

Every law of a loop offers (see :class:`OuterLaw`, :class:`AttitudeLaw`):

* ``reset()``: back to the initial state;
* ``update(inputs, dt) -> output``: one sample; ``dt`` is the interval the output is held for;
* ``align(previous_output, inputs)``: called, on a switch to this law, with the inputs its first
  ``update`` will get: seed the law's state so that this first output equals ``previous_output``
  (bumpless), or comes as close as the state allows;
* ``anti_windup(excess)``: ``excess`` = output commanded - delivered over the last period; take back
  the last state step where it pushed the output further into the saturation (docs/paper-notes.md X3);
* ``set_gains(gains)``: new gains, keeping the learned or integrated state where the law allows it
  (each law's docstring says what it keeps);
* ``gains``: the gains dataclass it was built with (quad_common.gains).

A law is published as a :class:`LawSpec` through a Python entry point of its loop's group
(:data:`ENTRY_POINT_GROUPS`, quad_common.laws finds them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

from quad_common.mathops import SCALAR
from quad_common.model import ModelCoefficients, QuadrotorParams, coefficients, commanded_rotor_relative_speed

#: The entry-point group of each loop's laws (``controller:=NAME`` picks one of them).
ENTRY_POINT_GROUPS = {loop: f"quad.laws.{loop}" for loop in ("altitude", "position", "attitude")}


class AxisInputs(NamedTuple):
    """One translational channel chi'' = b chi' + V + D (z: eq 3; x, y: eqs 1-2) at one sample."""

    position: float  # chi [m]
    velocity: float  # chi' [m/s]
    reference: float  # chi_d [m]
    reference_velocity: float  # chi_d' [m/s]
    reference_acceleration: float  # chi_d'' [m/s^2]


class AltitudeInputs(NamedTuple):
    """What an altitude law gets at an outer tick."""

    z: AxisInputs


class PositionInputs(NamedTuple):
    """What a horizontal position law gets at an outer tick (two channels)."""

    x: AxisInputs
    y: AxisInputs


class AttitudeInputs(NamedTuple):
    """What an attitude law gets at an inner tick: the measured attitude, the filtered setpoint, the
    observer's estimate (zeros when ``use_observer`` is off) and Omega_r of the previous command."""

    eta: tuple[float, float, float]  # (phi, theta, psi) [rad]
    omega: tuple[float, float, float]  # (phi', theta', psi') [rad/s]
    eta_d: tuple[float, float, float]  # filtered (phi_d, theta_d), psi_d [rad]
    eta_d_dot: tuple[float, float, float]  # [rad/s]
    eta_d_ddot: tuple[float, float, float]  # [rad/s^2]
    disturbance_estimate: tuple[float, float, float]  # mu1 [rad/s^2]
    rotor_relative_speed: float  # Omega_r [rad/s]


class ObserverInputs(NamedTuple):
    """What the disturbance observer gets at an inner tick: the measured Euler rates at t_k and the
    torques (u2, u3, u4) with their Omega_r over [t_{k-1}, t_k]."""

    rates: tuple[float, float, float]  # (phi', theta', psi') [rad/s]
    held_input: tuple[float, float, float]  # (u2, u3, u4)
    rotor_relative_speed: float  # Omega_r [rad/s]


def altitude_inputs(state, ref) -> AltitudeInputs:
    """From a quad_common.frames.VehicleState and ReferenceSample."""
    return AltitudeInputs(AxisInputs(state.z, state.vz, ref.z, ref.z_dot, ref.z_ddot))


def position_inputs(state, ref) -> PositionInputs:
    return PositionInputs(AxisInputs(state.x, state.vx, ref.x, ref.x_dot, ref.x_ddot),
                          AxisInputs(state.y, state.vy, ref.y, ref.y_dot, ref.y_ddot))


def observer_inputs(state, model: QuadrotorParams, command=None, applied=None, ops=SCALAR) -> ObserverInputs:
    """The observer's inputs at a tick: the torques of ``applied`` (u1..u4 the rotors delivered,
    ``torque_source: telemetry``, with ``applied_omega_r``) or of the held ``command`` (u1..u4), or none
    (the first tick: zero torques)."""
    rates = (state.phi_dot, state.theta_dot, state.psi_dot)
    if applied is not None:
        inputs, omega_r = applied
        return ObserverInputs(rates, tuple(inputs[1:]), omega_r)
    if command is None:
        return ObserverInputs(rates, (0.0, 0.0, 0.0), 0.0)
    return ObserverInputs(rates, tuple(command[1:]), commanded_rotor_relative_speed(model, *command, ops))


class OuterLaw(Protocol):
    """An altitude law (inputs AltitudeInputs, output Vz [m/s^2]) or a position law (inputs
    PositionInputs, output (Vx, Vy) [m/s^2])."""

    gains: Any

    def reset(self) -> None: ...
    def update(self, inputs, dt: float): ...
    def align(self, previous_output, inputs) -> None: ...
    def anti_windup(self, excess) -> None: ...
    def set_gains(self, gains) -> None: ...


class AttitudeLaw(Protocol):
    """An attitude law: AttitudeInputs -> (u2, u3, u4), the paper's inputs."""

    gains: Any

    def reset(self) -> None: ...
    def update(self, inputs: AttitudeInputs, dt: float) -> tuple: ...
    def align(self, previous_output, inputs: AttitudeInputs) -> None: ...
    def anti_windup(self, excess) -> None: ...
    def set_gains(self, gains) -> None: ...


class LawContext(NamedTuple):
    """What a law may be built from besides its gains: the controllers' nominal model and the backend."""

    model: QuadrotorParams
    ops: Any = SCALAR

    @property
    def coefficients(self) -> ModelCoefficients:
        return coefficients(self.model)


@dataclass(frozen=True)
class LawSpec:
    """A law as its entry point publishes it. ``name`` is what ``controller:=NAME`` selects and the prefix
    of its parameters (``NAME.<field>`` for every field of ``gains``, a quad_common.gains dataclass);
    ``build(gains, context)`` returns the law object."""

    name: str
    description: str
    gains: type
    build: Callable[[Any, LawContext], Any]
