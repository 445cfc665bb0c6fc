"""Per-axis baseline laws shared by the altitude and the horizontal-position loops.

The altitude channel (eq 3) and each horizontal channel (eqs 1-2) have the same form,
chi'' = b chi' + V + D, with the nominal model's drag b (b3 for z, b1 and b2 for x and y). The
baselines the paper compares against act on one such channel, so each is written once here, for one
axis with scalar gains; quad_altitude_ctrl.baselines flies one axis, quad_position_ctrl.baselines two
(implementation notes, section 7; docs/tuning.md for the gains).

Interface of every axis law (the loop protocol of quad_common.law_api on one channel): ``reset()``,
``update(a, dt) -> V`` with ``a`` a quad_common.law_api.AxisInputs, ``configure(...)`` (new gains, the
state kept: ``set_gains`` of the loop laws) and, for a bumpless runtime switch, ``align(previous, a)``:
called with the inputs the first ``update`` after the switch will get, it seeds the law's integrator
or adaptive state so that this first output equals ``previous`` (or comes as close as the state allows).
States advance after use (forward Euler), so ``align`` followed by ``update`` returns the seeded output.
``anti_windup(excess)`` takes back the last state step where it pushed the output further into a
saturation (:func:`taken_back`; ``excess`` = V commanded - V delivered over the period the output was
held, from the inner loop's allocation). Every value may be a scalar or, with ``ops=ARRAY``, an array
over batch members.

* :class:`ABAxis`: adaptive backstepping after [40] (Labbadi and Cherkaoui, Aerosp. Sci. Technol. 93
  (2019) 105306), as the notes give it::

      e1 = chi - chi_d,  alpha1 = chi_d' - c1 e1,  e2 = chi' - alpha1
      V  = chi_d'' - c1 (e2 - c1 e1) - b chi' - e1 - c2hat e2,   c2hat' = gamma e2^2

  The closed loop is e1' = e2 - c1 e1, e2' = -e1 - c2hat e2 + D. c2hat only grows; it starts at
  ``c2_initial`` (the notes measured the literal start at 0 badly detuned) and is clipped at ``c2_max``.
  align: c2hat = (rest - V_prev) / e2, clipped to [c2_initial, c2_max] (exact inside the range,
  otherwise the closest achievable output); unchanged where e2 = 0, where c2hat does not act.
* :class:`ISMCAxis`: integral sliding mode after [45] (not identified; the notes' standard form)::

      s = e' + k1 e + k2 int(e),   V = chi_d'' - b chi' - k1 e' - k2 e - k3 s - k4 sat(s / phi)

  so that s' = -k3 s - k4 sat(s/phi) + D. align: the output is strictly decreasing in int(e), so the
  value that reproduces V_prev always exists and is exact (s from the inverse of k3 s + k4 sat(s/phi),
  then int(e) = (s - e' - k1 e) / k2).
* :class:`PIDAxis`: the cascaded PID practitioners fly (PX4's multicopter position controller)::

      v_sp = chi_d' - kp_pos e                           position P -> velocity setpoint
      ev   = v_sp - chi'
      V    = chi_d'' + kp_vel ev + I - kd_vel dchi'/dt     velocity PID -> acceleration (+ feedforward)
      I'   = ki_vel ev, |I| <= integral_limit              anti-windup: the integrator is clamped

  The derivative acts on the measured velocity (no setpoint kick), by a backward difference over the
  sample (0 on the first sample). Model-free, as practitioners use it: no drag term. align: I = V_prev
  minus the other terms, clamped to the limit (exact inside it); the derivative restarts.
"""

from __future__ import annotations

from quad_common.law_api import AxisInputs
from quad_common.mathops import SCALAR

# Below this |regressor| an adaptive gain has no effect on the output, so align leaves it alone.
ALIGN_TINY = 1e-9


def taken_back(ops, previous, current, effect, excess):
    """Anti-windup by conditional integration (every law's ``anti_windup``): ``current``, or ``previous``
    where the state step previous -> current moved the law's output (by ``effect``: the step times the
    sign of d output / d state) further in the direction the actuators could not deliver (``excess`` =
    command - delivered > 0: they delivered less than asked). A step that eases the saturation, or any
    step while nothing saturated (excess 0), is kept, so a run without saturation is unchanged."""
    return ops.where(effect * excess > 0.0, previous, current)


def approach_speed(ops, error, gain, acceleration):
    """The speed a virtual control ``chi_d' - approach_speed(e)`` asks for to close the error ``e``:
    ``gain * e`` within |e| <= d = acceleration / gain^2 (the linear law, returned exactly), and
    ``sgn(e) sqrt(2 acceleration (|e| - d / 2))`` beyond, the speed from which a constant deceleration
    ``acceleration`` stops at the set-point (ArduPilot's sqrt controller). Both pieces and their slopes
    meet at |e| = d. ``acceleration`` = 0 (a number) keeps the linear law everywhere; an array of
    accelerations (one per batch member, the command filter's bound of docs/paper-notes.md T17) must be > 0."""
    linear = gain * error
    if isinstance(acceleration, float | int) and acceleration <= 0.0:
        return linear
    d = acceleration / (gain * gain)
    magnitude = abs(error)
    braking = ops.sign(error) * ops.sqrt(2.0 * acceleration * ops.maximum(magnitude - 0.5 * d, 0.0))
    return ops.where(magnitude > d, braking, linear)


def seeded_gain(ops, current, base, previous_output, regressor, low, high):
    """The adaptive gain k in ``output = base - k * regressor`` that reproduces ``previous_output``,
    clipped to [low, high] (the output is linear in k, so the clipped value is the closest achievable);
    ``current`` where the regressor is (almost) zero and k cannot change the output."""
    active = abs(regressor) > ALIGN_TINY
    safe = ops.where(active, regressor, 1.0)
    return ops.where(active, ops.clip((base - previous_output) / safe, low, high), current)


def sliding_value_for(ops, required, k3, k4, phi):
    """The s that solves k3 s + k4 sat(s / phi) = required (strictly increasing, piecewise linear)."""
    edge = k3 * phi + k4  # the value at s = phi
    inside = required / (k3 + k4 / phi)
    outside = (required - k4 * ops.sign(required)) / k3
    return ops.where(abs(required) <= edge, inside, outside)


class ABAxis:
    """Adaptive backstepping after [40], one axis."""

    def __init__(self, c1, adaptation_rate, c2_initial, c2_max, drag, ops=SCALAR):
        self.ops = ops
        self.configure(c1, adaptation_rate, c2_initial, c2_max, drag)
        self.reset()

    def configure(self, c1, adaptation_rate, c2_initial, c2_max, drag) -> None:
        """New gains; c2hat is kept, clipped to the new [c2_initial, c2_max] (after construction)."""
        self.c1, self.adaptation_rate, self.c2_initial, self.c2_max = c1, adaptation_rate, c2_initial, c2_max
        self.drag = drag
        if hasattr(self, "c2_hat"):
            self.c2_hat = self.ops.clip(self.c2_hat, c2_initial, c2_max)

    def reset(self) -> None:
        self.c2_hat = self.c2_initial
        self._step = None  # (c2hat before the last update, e2 then): what anti_windup may take back

    def _terms(self, a: AxisInputs):
        c1 = self.c1
        e1 = a.position - a.reference
        e2 = a.velocity - (a.reference_velocity - c1 * e1)
        rest = a.reference_acceleration - c1 * (e2 - c1 * e1) - self.drag * a.velocity - e1  # V without -c2hat e2
        return e2, rest

    def update(self, a: AxisInputs, dt):
        e2, rest = self._terms(a)
        v = rest - self.c2_hat * e2
        self._step = (self.c2_hat, e2)
        self.c2_hat = self.ops.minimum(self.c2_hat + dt * self.adaptation_rate * e2 * e2, self.c2_max)
        return v

    def anti_windup(self, excess) -> None:
        """Adaptation frozen in the saturated direction: dV/dc2hat = -e2."""
        if self._step is not None:
            previous, e2 = self._step
            self.c2_hat = taken_back(self.ops, previous, self.c2_hat, -(self.c2_hat - previous) * e2, excess)
            self._step = None

    def align(self, previous, a: AxisInputs) -> None:
        e2, rest = self._terms(a)
        self.c2_hat = seeded_gain(self.ops, self.c2_hat, rest, previous, e2, self.c2_initial, self.c2_max)
        self._step = None


class ISMCAxis:
    """Integral sliding mode after [45], one axis."""

    def __init__(self, k1, k2, k3, k4, boundary_layer, drag, ops=SCALAR):
        self.ops = ops
        self.configure(k1, k2, k3, k4, boundary_layer, drag)
        self.reset()

    def configure(self, k1, k2, k3, k4, boundary_layer, drag) -> None:
        """New gains; int(e) is kept (s then moves with k1, k2: the output may step)."""
        self.k1, self.k2, self.k3, self.k4, self.boundary_layer = k1, k2, k3, k4, boundary_layer
        self.drag = drag

    def reset(self) -> None:
        self.integral = 0.0
        self.surface = 0.0
        self._step = None  # int(e) before the last update

    def _terms(self, a: AxisInputs):
        e, e_dot = a.position - a.reference, a.velocity - a.reference_velocity
        # V without the s terms
        rest = a.reference_acceleration - self.drag * a.velocity - self.k1 * e_dot - self.k2 * e
        return e, e_dot, rest

    def update(self, a: AxisInputs, dt):
        e, e_dot, rest = self._terms(a)
        s = e_dot + self.k1 * e + self.k2 * self.integral
        v = rest - self.k3 * s - self.k4 * self.ops.sat(s / self.boundary_layer)
        self._step = self.integral
        self.integral = self.integral + dt * e
        self.surface = s
        return v

    def anti_windup(self, excess) -> None:
        """Conditional integration: dV/d int(e) = -k2 (k3 + k4 sat'(s/phi)) < 0."""
        if self._step is not None:
            self.integral = taken_back(self.ops, self._step, self.integral, -(self.integral - self._step), excess)
            self._step = None

    def align(self, previous, a: AxisInputs) -> None:
        e, e_dot, rest = self._terms(a)
        s = sliding_value_for(self.ops, rest - previous, self.k3, self.k4, self.boundary_layer)
        self.integral = (s - e_dot - self.k1 * e) / self.k2
        self._step = None


class PIDAxis:
    """Cascaded position P / velocity PID (PX4 style), one axis."""

    def __init__(self, position_gain, velocity_gain, velocity_integral_gain, velocity_derivative_gain,
                 integral_limit, ops=SCALAR):
        self.ops = ops
        self.configure(position_gain, velocity_gain, velocity_integral_gain, velocity_derivative_gain, integral_limit)
        self.reset()

    def configure(self, position_gain, velocity_gain, velocity_integral_gain, velocity_derivative_gain,
                  integral_limit) -> None:
        """New gains; the I term is kept, clamped to the new limit (after construction)."""
        self.position_gain, self.velocity_gain = position_gain, velocity_gain
        self.velocity_integral_gain, self.velocity_derivative_gain = velocity_integral_gain, velocity_derivative_gain
        self.integral_limit = integral_limit
        if hasattr(self, "integral"):
            self.integral = self.ops.clip(self.integral, -integral_limit, integral_limit)

    def reset(self) -> None:
        self.integral = 0.0  # in acceleration units (the I term itself)
        self.previous_velocity = None
        self._step = None  # the I term before the last update

    def _velocity_error(self, a: AxisInputs):
        velocity_setpoint = a.reference_velocity - self.position_gain * (a.position - a.reference)
        return velocity_setpoint - a.velocity

    def update(self, a: AxisInputs, dt):
        ev = self._velocity_error(a)
        derivative = 0.0 if self.previous_velocity is None else (a.velocity - self.previous_velocity) / dt
        v = (a.reference_acceleration + self.velocity_gain * ev + self.integral
             - self.velocity_derivative_gain * derivative)
        self._step = self.integral
        self.integral = self.ops.clip(self.integral + dt * self.velocity_integral_gain * ev, -self.integral_limit,
                                      self.integral_limit)
        self.previous_velocity = a.velocity
        return v

    def anti_windup(self, excess) -> None:
        """Conditional integration (PX4's rate-controller rule): dV/dI = 1."""
        if self._step is not None:
            self.integral = taken_back(self.ops, self._step, self.integral, self.integral - self._step, excess)
            self._step = None

    def align(self, previous, a: AxisInputs) -> None:
        ev = self._velocity_error(a)
        self.integral = self.ops.clip(previous - a.reference_acceleration - self.velocity_gain * ev,
                                      -self.integral_limit, self.integral_limit)
        self.previous_velocity = a.velocity
        self._step = None
