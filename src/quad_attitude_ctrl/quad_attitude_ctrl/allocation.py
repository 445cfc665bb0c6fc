"""Control allocation: the wrench the rotors can deliver, and what they cannot (not in the paper).

The paper's laws output (u1, u2, u3, u4) as if any value could be delivered; real rotors spin only
between 0 and w_max. ``allocation: none`` leaves the clipping to the plant (each w_i^2 is clipped
independently, which changes every input at once and tells no law about it: the paper's setting).
``allocation: prioritized`` (:class:`RotorAllocator`) inverts the corrected mixer (eq 7, M4) within the
rotor limits and, when the command does not fit, gives up the least important part first. In w^2 units
(total = sum of the w_i^2, roll = w3^2 - w1^2, pitch = w4^2 - w2^2, yaw = (w1^2 + w3^2) - (w2^2 + w4^2);
rotors 1 and 3 carry roll, 2 and 4 pitch) and with N = w_max^2:

1. thrust is never raised: a negative total becomes 0 (and the command is flagged infeasible);
2. roll and pitch are kept unless they alone do not fit: each pair can produce |roll| <= min(N, total/2)
   without raising the thrust (a rotor cannot go below 0), so each is clipped to that;
3. thrust is reduced where it leaves no room on top: with m = max(|roll|, |pitch|) the total is at
   most 4 N - 2 m;
4. yaw gets what is left: it shifts w^2 between the pairs and is clipped to the interval that keeps
   every rotor within [0, N] (an interval that always holds 0 once 1-3 hold).

So yaw is given up first; near full thrust the thrust goes next, and roll and pitch only when a pair
alone cannot produce them; near zero thrust roll and pitch are cut rather than the thrust raised. This
is the order of PX4's sequential desaturation with air-mode off (ControlAllocationSequentialDesaturation,
``MC_AIRMODE = 0``: thrust only reduced, yaw mixed last); ours solves the four-rotor case in closed form
instead of iterating along desaturation vectors. Raising the thrust to keep roll and pitch (PX4's
air-mode) was tried first and rejected: the baselines' torque transients then pushed u1 to 40 N, eight
times hover, and their x error after 2 s rose from 1 cm to 0.25 m RMS. A feasible command is returned
unchanged, bit for bit, so a run that never saturates flies exactly as with ``none``.

The result also says what was not delivered: ``excess`` = command - delivered per input (0 where
nothing changed). The laws with an integrator or adaptive state use its sign for anti-windup
(``anti_windup`` on every law; docs/paper-notes.md, section 12).

Infeasible input: a non-finite input (NaN, inf) is replaced by level hover thrust m g with zero torques
(the attitude node's safe output) and a negative thrust becomes 0 (with no torque: step 2); both are
flagged ``infeasible`` so the node counts and reports them. The output is always finite and within the
limits.

Every value may be a float (``ops=SCALAR``) or an array over batch members (``ops=ARRAY``).
"""

from __future__ import annotations

from typing import NamedTuple

from quad_common.mathops import SCALAR
from quad_common.model import QuadrotorParams

ALLOCATIONS = ("none", "prioritized")


class Allocation(NamedTuple):
    inputs: tuple  # (u1, u2, u3, u4) the rotors can deliver [N, N, N, N m]
    excess: tuple  # command - delivered, per input (0 where the command was delivered)
    infeasible: object  # bool (array): the command was non-finite or asked for negative thrust


class RotorAllocator:
    """The prioritized allocation of a command to rotors limited to [0, model.rotor_speed_max]."""

    def __init__(self, model: QuadrotorParams, ops=SCALAR):
        if not model.rotor_speed_max > 0.0:
            raise ValueError(f"rotor_speed_max must be > 0, got {model.rotor_speed_max!r}")
        self.model = model
        self.ops = ops
        self.kp, self.cd = model.thrust_factor, model.drag_torque_factor
        self.w_sq_max = model.rotor_speed_max * model.rotor_speed_max
        self.hover_total = model.mass * model.gravity / model.thrust_factor  # sum of w_i^2 at hover

    def allocate(self, u1, u2, u3, u4) -> Allocation:
        ops, kp, cd, top = self.ops, self.kp, self.cd, self.w_sq_max
        finite = ops.isfinite(u1) & ops.isfinite(u2) & ops.isfinite(u3) & ops.isfinite(u4)
        # In w^2 units: total = sum w_i^2, roll = w3^2 - w1^2, pitch = w4^2 - w2^2, yaw = odd - even pair.
        total = ops.where(finite, u1 / kp, self.hover_total)
        roll = ops.where(finite, u2 / kp, 0.0)
        pitch = ops.where(finite, u3 / kp, 0.0)
        yaw = ops.where(finite, u4 / cd, 0.0)
        infeasible = ops.where(finite, total < 0.0, True)
        # 1. thrust is never raised, so never below 0.
        total_ok = ops.maximum(total, 0.0)
        # 2. roll and pitch: each pair between 0 and N without more thrust.
        span = ops.minimum(top, 0.5 * total_ok)
        roll_ok = ops.clip(roll, -span, span)
        pitch_ok = ops.clip(pitch, -span, span)
        # 3. thrust reduced to leave room on top.
        half_span = 0.5 * ops.maximum(abs(roll_ok), abs(pitch_ok))
        total_ok = ops.minimum(total_ok, 4.0 * (top - half_span))
        # 4. yaw: w1^2, w3^2 = total/4 -+ roll/2 + yaw/4 and w2^2, w4^2 = total/4 -+ pitch/2 - yaw/4, each
        #    within [0, top].
        quarter = 0.25 * total_ok
        odd_low, odd_high = quarter - 0.5 * abs(roll_ok), quarter + 0.5 * abs(roll_ok)
        even_low, even_high = quarter - 0.5 * abs(pitch_ok), quarter + 0.5 * abs(pitch_ok)
        yaw_low = 4.0 * ops.maximum(-odd_low, even_high - top)
        yaw_high = 4.0 * ops.minimum(top - odd_high, even_low)
        yaw_ok = ops.clip(yaw, yaw_low, yaw_high)
        # An input that needed no change is passed on as it came (no round trip through w^2 units).
        inputs = tuple(ops.where(finite & (ok == wanted), command, factor * ok) for command, wanted, ok, factor in (
            (u1, total, total_ok, kp), (u2, roll, roll_ok, kp), (u3, pitch, pitch_ok, kp), (u4, yaw, yaw_ok, cd)))
        # Nothing is owed for a non-finite command: it was replaced, not cut short.
        excess = tuple(ops.where(finite, command - out, 0.0) for command, out in zip((u1, u2, u3, u4), inputs))
        return Allocation(inputs, excess, infeasible)


def roll_pitch_authority(model: QuadrotorParams, u1, ops=SCALAR):
    """The roll and pitch angular accelerations [rad/s^2] the rotors can give at the collective thrust ``u1``
    [N] without raising it, on the nominal model: a rotor pair's differential thrust is at most
    min(u1 / 2, Kp w_max^2) (step 2 of :class:`RotorAllocator`: neither rotor below 0 nor above w_max),
    times l / Ix and l / Iy (eqs 4-5). Yaw gets nothing of it when this is used up (yaw is given up first)."""
    span = ops.minimum(0.5 * ops.maximum(u1, 0.0), model.thrust_factor * model.rotor_speed_max * model.rotor_speed_max)
    return model.arm_length / model.inertia_x * span, model.arm_length / model.inertia_y * span


def unallocated_acceleration(commanded, applied, commanded_thrust, delivered_thrust, gravity):
    """(Vx, Vy, Vz) commanded minus realized. ``applied`` is what eqs (9)-(11) could honour (after the Vz
    clip and the tilt limit); a thrust change keeps the thrust direction, so the realized accelerations
    are (Vx, Vy, Vz + g) x delivered / commanded thrust (eq 8). Written as (commanded - applied) +
    applied x (1 - ratio), both terms exactly 0 where nothing was limited: round-off must not read as a
    saturation to the laws' anti-windup."""
    loss = 1.0 - delivered_thrust / commanded_thrust
    vx, vy, vz = applied
    return (commanded[0] - vx + vx * loss, commanded[1] - vy + vy * loss, commanded[2] - vz + (vz + gravity) * loss)
