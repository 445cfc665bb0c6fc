"""Sensor noise: white Gaussian noise plus a constant bias on every odometry and IMU channel (not in the
paper, whose controllers see the exact state).

One model for the plant node, the in-process oracle and the Monte Carlo batch. The noise is added to the
quantities the messages carry, in their frames (REP-103/145):

* odometry (channels 0-11): position (world x, y, z) [m]; attitude as a small rotation about the world
  x, y, z axes [rad], composed before the true orientation (q = dq(roll, pitch, yaw) q_true, dq from the
  ZYX angles); body-frame velocity (x, y, z) [m/s]; body rates (p, q, r) [rad/s];
* IMU (channels 12-20): orientation (as the odometry's attitude), angular velocity (p, q, r), linear
  acceleration (the specific force, body x, y, z) [m/s^2].

Each channel gets ``bias + std * n`` with n a standard normal drawn from a counter-based generator: n is
a pure function of (seed, member, tick, channel), two splitmix64 hashes turned into a normal by
Box-Muller, so a value never depends on the order or the number of draws before it. That is what keeps
the graph bit-identical to the oracle with noise on (the plant node and the oracle draw the same number
for the same tick and channel), and lets one batch member be re-run alone. ``member`` is 0 for a single
run; the batch gives member m of its seed the index m.

Covariances (REP-145 style): the messages' diagonal covariance entries carry std^2 of their channel
(pose: x, y, z, rotation about x, y, z; twist: body linear, body angular; IMU: orientation, angular
velocity, linear acceleration); the bias is a constant error and is not in them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_common.frames import OdometryFields, euler_to_quaternion, quaternion_multiply
from quad_common.mathops import SCALAR

ODOMETRY_GROUPS = ("position", "attitude", "velocity", "rate")  # 3 channels each, in this order
IMU_GROUPS = ("orientation", "angular_velocity", "linear_acceleration")
CHANNELS = 3 * (len(ODOMETRY_GROUPS) + len(IMU_GROUPS))  # 21
_ODOM = {g: slice(3 * i, 3 * i + 3) for i, g in enumerate(ODOMETRY_GROUPS)}
_IMU = {g: slice(12 + 3 * i, 15 + 3 * i) for i, g in enumerate(IMU_GROUPS)}

_MASK = np.uint64(0xFFFFFFFFFFFFFFFF)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TWO_PI = 2.0 * math.pi


def _splitmix64(z: np.ndarray) -> np.ndarray:
    """The splitmix64 finalizer (Steele, Lea & Flood 2014) on uint64 arrays (wrapping arithmetic)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def _member_key(seed: int, member) -> np.ndarray:
    with np.errstate(over="ignore"):
        return _splitmix64(np.uint64(seed) * _GOLDEN + np.asarray(member, dtype=np.uint64) * _M2
                           + np.uint64(0x632BE59BD9B4E019))


BLOCK_TICKS = 500  # a single run draws its noise this many ticks at a time (the same numbers, fewer NumPy calls)


def _normals(key: np.ndarray, tick, channels: int = CHANNELS) -> np.ndarray:
    """n of tick(s) ``tick`` (an int, or an array of ticks: then the last axis) for ``key``'s member(s)."""
    ticks = np.asarray(tick, dtype=np.uint64)
    draws = np.arange(2 * channels, dtype=np.uint64).reshape((2, channels) + (1,) * (key.ndim + ticks.ndim))
    counters = ticks * np.uint64(2 * CHANNELS) + draws
    bits = _splitmix64(key[..., None] + counters * _GOLDEN if ticks.ndim else key + counters * _GOLDEN)
    u = ((bits >> _S11).astype(np.float64) + 1.0) * 2.0 ** -53  # (0, 1]; uint64 arrays wrap without a warning
    return np.sqrt(-2.0 * np.log(u[0])) * np.cos(_TWO_PI * u[1])


def standard_normals(seed: int, member, tick: int) -> np.ndarray:
    """n[channel] (shape (CHANNELS,) + shape of ``member``): the standard normals of one tick."""
    return _normals(_member_key(seed, member), tick)


@dataclass(frozen=True)
class SensorNoise:
    """Per-channel standard deviations and biases (21 each, channel order of the module docstring)."""

    seed: int = 0
    std: tuple[float, ...] = (0.0,) * CHANNELS
    bias: tuple[float, ...] = (0.0,) * CHANNELS

    def __post_init__(self):
        for name in ("std", "bias"):
            values = tuple(float(v) for v in getattr(self, name))
            if len(values) != CHANNELS or not all(math.isfinite(v) for v in values):
                raise ValueError(f"{name} must be {CHANNELS} finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, values)
        if min(self.std) < 0.0:
            raise ValueError(f"std must be >= 0, got {self.std!r}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        object.__setattr__(self, "_std", np.asarray(self.std))
        object.__setattr__(self, "_bias", np.asarray(self.bias))
        object.__setattr__(self, "_blocks", {})  # member -> (block index, errors of its ticks as tuples)

    @classmethod
    def from_groups(cls, seed: int = 0, **groups) -> SensorNoise:
        """From ``<group>_std`` and ``<group>_bias`` triples (groups: odometry's position, attitude,
        velocity, rate; the IMU's imu_orientation, imu_angular_velocity, imu_linear_acceleration);
        a group left out is 0."""
        std, bias = [0.0] * CHANNELS, [0.0] * CHANNELS
        slices = {**_ODOM, **{f"imu_{g}": s for g, s in _IMU.items()}}
        for name, values in groups.items():
            group, _, kind = name.rpartition("_")
            if group not in slices or kind not in ("std", "bias"):
                raise ValueError(f"unknown noise group {name!r} (known: {', '.join(slices)} with _std or _bias)")
            (std if kind == "std" else bias)[slices[group]] = [float(v) for v in values]
        return cls(int(seed), tuple(std), tuple(bias))

    @property
    def active(self) -> bool:
        """Whether any channel has noise or bias (the plant then also publishes the true state)."""
        return any(self.std) or any(self.bias)

    def errors(self, tick: int, member=0) -> tuple:
        """The 21 channel errors bias + std n of one tick (floats, or arrays over ``member``).

        One member (a single run) draws BLOCK_TICKS ticks at once and keeps them: a draw is a function
        of (seed, member, tick, channel) only, so which block computed it cannot change it."""
        if np.ndim(member) == 0:
            index, row = divmod(int(tick), BLOCK_TICKS)
            cached = self._blocks.get(member)
            if cached is None or cached[0] != index:
                ticks = np.arange(index * BLOCK_TICKS, (index + 1) * BLOCK_TICKS, dtype=np.uint64)
                n = _normals(_member_key(self.seed, member), ticks)  # (channels, ticks)
                cached = self._blocks[member] = (index, [tuple(e) for e in
                                                         (self._bias[:, None] + self._std[:, None] * n).T.tolist()])
            return cached[1][row]
        n = standard_normals(self.seed, member, tick)
        return tuple(b + s * v for b, s, v in zip(self.bias, self.std, n))

    def odometry(self, fields: OdometryFields, errors, ops=SCALAR) -> OdometryFields:
        """The measured odometry: ``fields`` (the truth) with the odometry channels of ``errors``."""
        e = errors
        (x, y, z), (vx, vy, vz), (p, q, r) = fields.position, fields.linear_body, fields.angular_body
        return OdometryFields(
            (x + e[0], y + e[1], z + e[2]),
            quaternion_multiply(euler_to_quaternion(e[3], e[4], e[5], ops), fields.orientation),
            (vx + e[6], vy + e[7], vz + e[8]),
            (p + e[9], q + e[10], r + e[11]),
        )

    def imu(self, orientation, angular_velocity, specific_force, errors):
        """The measured IMU channels (orientation quaternion, body rates, specific force)."""
        e = errors
        (p, q, r), (ax, ay, az) = angular_velocity, specific_force
        return (quaternion_multiply(euler_to_quaternion(e[12], e[13], e[14]), orientation),
                (p + e[15], q + e[16], r + e[17]), (ax + e[18], ay + e[19], az + e[20]))

    def odometry_covariance(self) -> tuple[list[float], list[float]]:
        """(pose, twist) 6x6 row-major covariances with std^2 on the diagonal (REP-145)."""
        v = [s * s for s in self.std]
        return _diagonal(v[0:3] + v[3:6]), _diagonal(v[6:9] + v[9:12])

    def imu_covariance(self) -> tuple[list[float], list[float], list[float]]:
        """(orientation, angular velocity, linear acceleration) 3x3 covariances (REP-145)."""
        v = [s * s for s in self.std]
        return _diagonal(v[12:15]), _diagonal(v[15:18]), _diagonal(v[18:21])


def _diagonal(values) -> list[float]:
    n = len(values)
    out = [0.0] * (n * n)
    for i, value in enumerate(values):
        out[i * n + i] = value
    return out
