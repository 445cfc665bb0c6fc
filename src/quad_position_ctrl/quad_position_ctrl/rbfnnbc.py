"""RBFNNBC: radial basis function neural network backstepping control of x and y (eqs 26-34).

Per horizontal axis chi in {x, y}:

    e     = chi - chi_d                                  tracking error
    alpha = chi_d' - Lambda e                            virtual control (after eq 27)
    eps   = chi' - alpha                                 (after eq 28)
    V     = -e - K eps - W^T xi(X)                       (33)
    W'    = gamma (xi eps - tau W)                       (34)
    xi_j  = exp(-||X - c_j||^2 / (2 b^2))                (30), Gaussian basis

The network stands in for f(chi) + Delta - alpha' (eq 30), so the law carries no explicit feedforward.
Unstated choices: the network input X = (e, eps) (the errors the update law is driven by), centres
c_j = (c_j, c_j) with Table 1's c = 0, 0.1, ..., 0.5 and width b = 2, zero initial weights, leakage
tau = 0.01. With these centres and width every basis function is close to 1 near the origin, so the
network acts mostly as an adaptive bias (documented in docs/paper-notes.md).

Bumpless switch (``align``, not in the paper): the output is V = -e - K eps - W^T xi, so the weights are
moved by the smallest change (least norm) that makes W^T xi give the previous output exactly:
W += xi (target - W^T xi) / ||xi||^2 (xi > 0 always; left alone if ||xi|| underflows).

Bounded approach (``approach_acceleration`` a, not in the paper; docs/paper-notes.md P7): the virtual
control asks for the speed Lambda e only within |e| <= a / Lambda^2 and for sqrt(2 a (|e| - a / (2 Lambda^2)))
beyond (quad_common.axis_laws.approach_speed), the speed from which a deceleration a stops at the
reference. Lambda = 8 asks for 8 m/s per metre of error: after a large error (a start transient beyond the
tilt limit, an initial offset with a strong disturbance) the vehicle gathers a speed that the tilt limit
(g tan 0.6 = 6.7 m/s^2) cannot take off before the reference, overshoots by tens of centimetres and
swings the attitude from one tilt limit to the other. a = 0 restores the printed law; with the default
a = 2 m/s^2 the linear region is |e| <= 3.1 cm, which the paper run never leaves (its largest x, y error
is 3.0 cm), so that run is unchanged. 2 m/s^2 is about the braking the tilt limit leaves in the worst case of
the robustness Monte Carlo ((g - 3) tan 0.6 - 3 = 1.7 m/s^2 against a disturbance of 3 m/s^2 on every axis);
3 m/s^2, the value before, overshot where the disturbance took more of the budget (docs/paper-notes.md P7).

Position filter (``position_filter`` w_c, not in the paper; docs/paper-notes.md P8): e uses the position
of a complementary filter of the measured position and velocity, x^_k = p + k (x_k - p) with the
prediction p = x^_{k-1} + dt x'_{k-1} and k = 1 - exp(-w_c dt): the velocity carries the motion, the
measured position corrects its drift with crossover w_c. Why: the law's gain on the position error is
1 + K Lambda = 129 m/s^2 per metre, so 2 mm of white position noise becomes 26 mrad of tilt noise at the
outer rate, which the command filter's eta_d'' passes with gain w_n^2 = 1600; the torques it asks for
saturate a light vehicle's rotors and the allocation gives up yaw. Without noise the filter changes the
paper run by round-off of the prediction (x RMSE 0.01179 -> 0.01178 m at w_c = 10 rad/s). The filter
starts on the first measurement and restarts there after ``align``. w_c = 0: the measured position, as
printed.

Anti-windup (``anti_windup``, not in the paper; docs/paper-notes.md X3): when the inner loop could not
deliver an axis's V of the last outer period, that axis's last weight step is taken back if it moved V
(by -sum_j xi_j dW_j) further in that direction: the network does not learn the saturation as part of
the plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quad_common.axis_laws import approach_speed, taken_back
from quad_common.gains import Gains, gain
from quad_common.law_api import AxisInputs, LawSpec, PositionInputs
from quad_common.mathops import SCALAR


def _some_centres(g):
    return None if len(g.centres) else ("centres", "needs at least one centre")


@dataclass(frozen=True)
class RBFNNBCGains(Gains):
    virtual_gain: tuple[float, float] = gain((8.0, 8.0), "Lambda_chi (x, y)", unit="1/s", source="Table 1", low=0.0,
                                             low_open=True)
    error_gain: tuple[float, float] = gain((16.0, 16.0), "K (x, y)", source="Table 1", low=0.0, low_open=True)
    learning_rate: tuple[float, float] = gain((0.02, 0.02), "gamma (x, y) of eq (34)", source="Table 1", low=0.0)
    leakage: float = gain(0.01, "leakage tau of eq (34)", source="not stated", low=0.0)
    centres: tuple[float, ...] = gain((0.0, 0.1, 0.2, 0.3, 0.4, 0.5), "RBF centres c_j (the network input (e, eps) "
                                      "is our choice)", source="Table 1", any_length=True)
    width: float = gain(2.0, "RBF width b", source="Table 1", low=0.0, low_open=True)
    approach_acceleration: float = gain(2.0, "deceleration a of the bounded approach: the virtual control asks "
                                        "for Lambda e within |e| <= a / Lambda^2 and sqrt(2 a |e|) beyond; 0 = "
                                        "the printed Lambda e everywhere", unit="m/s^2",
                                        source="not in the paper (overshoot after a saturated transient)", low=0.0)
    position_filter: float = gain(10.0, "crossover w_c of the complementary filter of the measured position "
                                  "and velocity that e uses; 0 = the measured position", unit="rad/s",
                                  source="not in the paper (sensor noise)", low=0.0)

    rules = (_some_centres,)


class _AxisNetwork:
    """One axis of eqs (33)-(34)."""

    def __init__(self, gains: RBFNNBCGains, axis: int, ops):
        self.ops = ops
        self.configure(gains, axis)
        self.weights = [0.0] * len(gains.centres)
        self._step = None  # (weights, basis) of the last update
        self._estimate = None  # (filtered position, measured velocity) of the last update

    def configure(self, gains: RBFNNBCGains, axis: int) -> None:
        self.virtual_gain = gains.virtual_gain[axis]
        self.approach_acceleration = gains.approach_acceleration
        self.position_filter = gains.position_filter
        self.error_gain = gains.error_gain[axis]
        self.learning_rate = gains.learning_rate[axis]
        self.leakage = gains.leakage
        self.centres = gains.centres
        self.inv_two_b_sq = 1.0 / (2.0 * gains.width * gains.width)
        self._step = None

    def position(self, a: AxisInputs, dt):
        """The position e is taken from (module docstring, position filter); ``dt`` advances the filter,
        None (``align``) restarts it on the measurement."""
        if dt is None:
            self._estimate = None
            return a.position
        position = a.position
        if self.position_filter > 0.0 and self._estimate is not None:
            previous, velocity = self._estimate
            predicted = previous + dt * velocity
            position = predicted + (1.0 - math.exp(-self.position_filter * dt)) * (a.position - predicted)
        if self.position_filter > 0.0:
            self._estimate = (position, a.velocity)
        return position

    def errors(self, a: AxisInputs, dt=None):
        """(e, eps): the tracking error and the error to the virtual control alpha (``dt``: see position)."""
        e = self.position(a, dt) - a.reference
        alpha = a.reference_velocity - approach_speed(self.ops, e, self.virtual_gain, self.approach_acceleration)
        return e, a.velocity - alpha

    def update(self, a: AxisInputs, dt):
        e, eps = self.errors(a, dt)
        exp, k = self.ops.exp, self.inv_two_b_sq
        basis = [exp(-((e - c) * (e - c) + (eps - c) * (eps - c)) * k) for c in self.centres]
        network = 0.0
        for w, xi in zip(self.weights, basis):
            network = network + w * xi
        command = -e - self.error_gain * eps - network  # eq (33)
        rate, leak = self.learning_rate, self.leakage
        self._step = (self.weights, basis)
        self.weights = [w + dt * rate * (xi * eps - leak * w) for w, xi in zip(self.weights, basis)]  # eq (34)
        self.network_output = network
        return command

    def anti_windup(self, excess) -> None:
        if self._step is None:
            return
        weights, basis = self._step
        effect = 0.0
        for old, new, xi in zip(weights, self.weights, basis):
            effect = effect - (new - old) * xi  # dV = -xi^T dW
        self.weights = [taken_back(self.ops, old, new, effect, excess) for old, new in zip(weights, self.weights)]
        self._step = None

    def align(self, previous, a: AxisInputs):
        ops = self.ops
        e, eps = self.errors(a)
        exp, k = ops.exp, self.inv_two_b_sq
        basis = [exp(-((e - c) * (e - c) + (eps - c) * (eps - c)) * k) for c in self.centres]
        network, norm_sq = 0.0, 0.0
        for w, xi in zip(self.weights, basis):
            network = network + w * xi
            norm_sq = norm_sq + xi * xi
        target = -e - self.error_gain * eps - previous  # the W^T xi that reproduces the previous output
        active = norm_sq > 1e-300
        step = ops.where(active, (target - network) / ops.where(active, norm_sq, 1.0), 0.0)
        self.weights = [w + step * xi for w, xi in zip(self.weights, basis)]
        self._step = None


class PositionRBFNNBC:
    """The horizontal position law. ``update`` runs once per outer sample and returns (Vx, Vy).
    ``set_gains`` keeps the learned weights W, unless the number of centres changes: the weights of one
    basis do not carry over to another, so they restart at zero then."""

    def __init__(self, gains: RBFNNBCGains, ops=SCALAR):
        self.gains = gains
        self.ops = ops
        self.reset()

    def reset(self) -> None:
        self.axes = (_AxisNetwork(self.gains, 0, self.ops), _AxisNetwork(self.gains, 1, self.ops))

    def set_gains(self, gains: RBFNNBCGains) -> None:
        keep = len(gains.centres) == len(self.gains.centres)
        self.gains = gains
        if not keep:
            self.reset()
            return
        for i, axis in enumerate(self.axes):
            axis.configure(gains, i)

    def update(self, inputs: PositionInputs, dt):
        # chi_d'' enters only through the network's target (eq 30), not the law itself.
        return self.axes[0].update(inputs.x, dt), self.axes[1].update(inputs.y, dt)

    def align(self, previous_output, inputs: PositionInputs) -> None:
        """Seed the weights so that the next ``update`` with these inputs returns ``previous_output``."""
        self.axes[0].align(previous_output[0], inputs.x)
        self.axes[1].align(previous_output[1], inputs.y)

    def anti_windup(self, excess) -> None:
        """``excess`` = (Vx, Vy) commanded - delivered over the last outer period (module docstring)."""
        self.axes[0].anti_windup(excess[0])
        self.axes[1].anti_windup(excess[1])


LAW = LawSpec("rbfnnbc", "RBF neural-network backstepping (proposed, eqs 26-34)", RBFNNBCGains,
              lambda gains, context: PositionRBFNNBC(gains, context.ops))
