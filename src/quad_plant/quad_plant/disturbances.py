"""External disturbances D_x, D_y, D_z, D_phi, D_theta, D_psi of eqs (1)-(6), as smooth functions of time.

Model, per axis a (units: m/s^2 on x, y, z; rad/s^2 on phi, theta, psi):

    D_a(t) = A_a sin(w_a t + phase_a) + G_a(t)

* The sinusoid is the paper's (Section IV): A = 2, w = 0.8 rad/s, phase 0 on all six axes.
* G_a(t) is an optional random gust (not in the paper; off by default), a random-phase multisine:

      G_a(t) = c_a sum_{k=0}^{K-1} sin(W_ak t + p_ak),     c_a = rms_a sqrt(2 / K)

  The band [f_lo, f_hi] (Hz) is split into K equal bins and W_ak / (2 pi) is drawn uniformly inside bin k
  (stratified: the components are distinct and cover the band); p_ak is uniform on [0, 2 pi). With
  distinct frequencies the long-time mean of G_a^2 is K c_a^2 / 2 = rms_a^2, so ``rms_a`` is the gust's
  RMS; over a window of length T the measured RMS deviates by cross terms of relative size about
  1 / (T * 2 pi * frequency spacing). Once drawn, G is a deterministic smooth function of t: it is
  evaluated at every RK4 stage time, in any order, and a run is reproduced by its seed. G_a(0) is not
  zero in general (the gust is "already blowing" at t = 0).

Random draws (``numpy.random.default_rng``), from one integer ``gust_seed``:

* the frequencies from ``SeedSequence(gust_seed)``: one (6, K) draw, shared by every member of a batch;
* the phases of member m from ``SeedSequence(gust_seed, spawn_key=(m,))``: a (6, K) draw per member, so
  members are independent realisations. A batch of B members starting at ``gust_member`` = m0 holds
  members m0 .. m0 + B - 1; a single run with ``gust_member=m`` reproduces member m of any batch drawn
  from the same seed (exactly up to round-off: the batch sums its components in another order).

Draws always cover all six axes (in :data:`AXES` order) whatever the rms values, so changing one axis's
rms never changes another axis's realisation. Sharing the frequencies lets a batch evaluate the
transcendental functions on 6 x K values per call instead of 6 x B x K (sin(W t + p) =
sin(W t) cos p + cos(W t) sin p): float64 ``np.sin`` costs about 10-16 ns per element here.

Amplitudes, frequencies, phases and rms values may be floats or NumPy arrays of shape (B,) (one value per
batch member); ``evaluate`` then returns arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

AXES = ("x", "y", "z", "phi", "theta", "psi")
N_AXES = len(AXES)

PAPER_AMPLITUDE = (2.0,) * N_AXES  # Section IV: D_i = 2 sin(0.8 t), i = x, y, z, phi, theta, psi
PAPER_FREQUENCY_RAD_S = (0.8,) * N_AXES
PAPER_PHASE_RAD = (0.0,) * N_AXES


def gust_frequencies(seed: int, components: int, band_hz: tuple[float, float]) -> np.ndarray:
    """The gust's angular frequencies [rad/s], shape (6, K): K stratified draws per axis."""
    lo, hi = band_hz
    u = np.random.default_rng(np.random.SeedSequence(seed)).uniform(0.0, 1.0, size=(N_AXES, components))
    return 2.0 * math.pi * (lo + (np.arange(components) + u) * ((hi - lo) / components))


def gust_phases(seed: int, member: int, components: int) -> np.ndarray:
    """The phases [rad] of batch member ``member``, shape (6, K)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(member,)))
    return rng.uniform(0.0, 2.0 * math.pi, size=(N_AXES, components))


def _is_zero(value) -> bool:
    return bool(np.all(np.asarray(value) == 0.0))


class Disturbance:
    """D(t) of eqs (1)-(6): the paper's sinusoid per axis plus an optional seeded random gust.

    ``evaluate(t)`` returns the tuple (Dx, Dy, Dz, Dphi, Dtheta, Dpsi) at time t [s] (a float).

    Each sequence argument has six entries in :data:`AXES` order; each entry is a float or an array of
    shape (B,). ``batch_size=None``: one gust realisation (member ``gust_member`` of seed ``gust_seed``).
    ``batch_size=B``: B independent realisations, members ``gust_member`` .. ``gust_member + B - 1``."""

    def __init__(
        self,
        amplitude: Sequence = PAPER_AMPLITUDE,
        frequency_rad_s: Sequence = PAPER_FREQUENCY_RAD_S,
        phase_rad: Sequence = PAPER_PHASE_RAD,
        gust_rms: Sequence = (0.0,) * N_AXES,
        gust_seed: int = 0,
        gust_components: int = 8,
        gust_band_hz: tuple[float, float] = (0.05, 1.0),
        batch_size: int | None = None,
        gust_member: int = 0,
    ):
        for name, seq in (("amplitude", amplitude), ("frequency_rad_s", frequency_rad_s),
                          ("phase_rad", phase_rad), ("gust_rms", gust_rms)):
            if len(seq) != N_AXES:
                raise ValueError(f"{name} must have {N_AXES} entries (one per axis {AXES}), got {len(seq)}")
        if int(gust_components) != gust_components or gust_components < 1:
            raise ValueError(f"gust_components must be an integer >= 1, got {gust_components!r}")
        lo, hi = float(gust_band_hz[0]), float(gust_band_hz[1])
        if not 0.0 <= lo < hi:
            raise ValueError(f"gust_band_hz must satisfy 0 <= lo < hi, got {gust_band_hz!r}")
        if any(np.any(np.asarray(r) < 0.0) for r in gust_rms):
            raise ValueError(f"gust_rms must be >= 0, got {gust_rms!r}")
        if batch_size is not None and batch_size < 1:
            raise ValueError(f"batch_size must be >= 1 or None, got {batch_size!r}")

        self.amplitude = tuple(amplitude)
        self.frequency_rad_s = tuple(frequency_rad_s)
        self.phase_rad = tuple(phase_rad)
        self.gust_rms = tuple(gust_rms)
        self.gust_seed = int(gust_seed)
        self.gust_components = K = int(gust_components)
        self.gust_band_hz = (lo, hi)
        self.batch_size = batch_size
        self.gust_member = int(gust_member)

        #: gust angular frequencies [rad/s] (6, K), shared by all members; phases [rad] (6, K) or (6, B, K)
        self.gust_omega = gust_frequencies(self.gust_seed, K, self.gust_band_hz)
        if batch_size is None:
            self.gust_phase = gust_phases(self.gust_seed, self.gust_member, K)
        else:
            self.gust_phase = np.stack([gust_phases(self.gust_seed, self.gust_member + m, K)
                                        for m in range(batch_size)], axis=1)

        sines = [i for i in range(N_AXES) if not _is_zero(self.amplitude[i])]
        gusts = [i for i in range(N_AXES) if not _is_zero(self.gust_rms[i])]
        self._active = bool(sines or gusts)
        self._zero = (0.0,) * N_AXES
        scale = math.sqrt(2.0 / K)
        self._vector = batch_size is not None or any(
            isinstance(v, np.ndarray)
            for seq in (self.amplitude, self.frequency_rad_s, self.phase_rad, self.gust_rms) for v in seq)

        self._last = (None, None)  # (t, D(t)) of the last evaluation: RK4's last stage is the next step's start
        if not self._vector:
            # One run: plain floats and the math module (this is called at every RK4 stage).
            self._sine_terms = [(i, float(self.amplitude[i]), float(self.frequency_rad_s[i]),
                                 float(self.phase_rad[i])) for i in sines]
            self._gust_terms = [(i, float(self.gust_rms[i]) * scale,
                                 tuple(zip(self.gust_omega[i].tolist(), self.gust_phase[i].tolist())))
                                for i in gusts]
            return
        self._sine_terms = [(i, self.amplitude[i], self.frequency_rad_s[i], self.phase_rad[i]) for i in sines]
        # The sine axes as rows of (S, ...) arrays: one sin() call for all of them (the same elementwise
        # arithmetic as one call per axis, a sixth of the calls).
        self._sine_axes = sines
        if sines:
            rows = np.array(np.broadcast_arrays(*(np.asarray(term[j], dtype=float) for j in (1, 2, 3)
                                                  for term in self._sine_terms)))  # (3 S, ...)
            self._sine_a, self._sine_w, self._sine_p = np.split(rows, 3)
        self._gust_axes = gusts
        self._gust_c = [np.asarray(self.gust_rms[i], dtype=float) * scale for i in gusts]
        self._gust_w = self.gust_omega[gusts]  # (G, K)
        if batch_size is None:
            self._gust_p = self.gust_phase[gusts]  # (G, K): one realisation, rms arrays broadcast over it
        else:
            p = self.gust_phase[gusts]  # (G, B, K)
            self._gust_cs = np.concatenate([np.cos(p), np.sin(p)], axis=-1)  # (G, B, 2K)

    @classmethod
    def none(cls, batch_size: int | None = None) -> Disturbance:
        """No disturbance at all."""
        return cls(amplitude=(0.0,) * N_AXES, batch_size=batch_size)

    @classmethod
    def paper(cls, batch_size: int | None = None) -> Disturbance:
        """Section IV: D_i = 2 sin(0.8 t) on all six axes, no gust."""
        return cls(batch_size=batch_size)

    @property
    def active(self) -> bool:
        """False when D(t) is identically zero (the plant then skips evaluating it)."""
        return self._active

    def evaluate(self, t: float):
        """(Dx, Dy, Dz, Dphi, Dtheta, Dpsi) at time ``t`` [s]."""
        if not self._active:
            return self._zero
        if self._last[0] == t:  # the same t, the same D (exactly): the plant's last stage is the next start
            return self._last[1]
        out = [0.0] * N_AXES
        if not self._vector:
            sin = math.sin
            for i, a, w, p in self._sine_terms:
                out[i] = a * sin(w * t + p)
            for i, c, comps in self._gust_terms:
                g = 0.0
                for w, p in comps:
                    g += sin(w * t + p)
                out[i] += c * g
            out = tuple(out)
            self._last = (t, out)
            return out
        if self._sine_axes:
            values = self._sine_a * np.sin(self._sine_w * t + self._sine_p)
            for row, i in enumerate(self._sine_axes):
                out[i] = values[row]
        if self._gust_axes:
            wt = self._gust_w * t
            if self.batch_size is None:
                g = np.sin(wt + self._gust_p).sum(axis=-1)  # (G,)
            else:
                # sum_k cos(p) sin(W t) + sin(p) cos(W t), as one batched mat-vec: (G, B, 2K) @ (G, 2K, 1)
                v = np.concatenate([np.sin(wt), np.cos(wt)], axis=-1)[..., None]
                g = np.matmul(self._gust_cs, v)[..., 0]  # (G, B)
            for row, i in enumerate(self._gust_axes):
                out[i] = out[i] + self._gust_c[row] * g[row]
        out = tuple(out)
        self._last = (t, out)
        return out

    def gust(self, t):
        """The gust part G(t) alone (six values), for plots and tests.

        Without a batch, ``t`` may be an array of times: each value then has the shape of ``t``."""
        scale = math.sqrt(2.0 / self.gust_components)
        out = []
        for i in range(N_AXES):
            if _is_zero(self.gust_rms[i]):
                out.append(0.0)
                continue
            if self.batch_size is None:
                arg = np.multiply.outer(np.asarray(t, dtype=float), self.gust_omega[i]) + self.gust_phase[i]
            else:
                arg = self.gust_omega[i] * t + self.gust_phase[i]  # (B, K)
            out.append(np.asarray(self.gust_rms[i], dtype=float) * scale * np.sin(arg).sum(axis=-1))
        return tuple(out)
