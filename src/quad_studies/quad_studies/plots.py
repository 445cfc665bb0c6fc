"""Figures of a recorded run, laid out like the paper's Figs. 3-7, as PNG files (matplotlib, Agg).

:func:`plot_run` writes, for one run (a run directory, a bag, an MCAP file, or an ``.npz`` written by
``quad bag export --format npz``):

* ``fig3_position.png``: x, y, z against the reference given to the controllers (x_d, y_d, z_d);
* ``fig4_position_errors.png``: e_x, e_y, e_z (actual - desired);
* ``fig5_attitude.png``: phi, theta against the filtered desired angles, psi against psi_d;
* ``fig6_yaw_error.png``: e_psi, wrapped to [-pi, pi];
* ``fig7_control_inputs.png``: u1 [N], u2, u3 [N], u4 [N m];
* ``observer.png``: the observer's estimate d_hat of (D_phi, D_theta, D_psi) against the true
  disturbance.

:func:`plot_overlay` writes the same files with several runs overlaid (one colour per run; the
references and the true disturbance of each run dashed in its colour, since runs may differ in them).
Errors are those of :mod:`quad_common.metrics` (``tracking_error``), so a plot and ``metrics.json``
agree. Figures are drawn on ``matplotlib.figure.Figure`` objects, never through pyplot's global
state, so plotting needs no display and leaves no open figures behind.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from quad_common.metrics import SIGNALS, tracking_error
from quad_recording.bag_signals import load_signals
from quad_recording.bag_tools import BagError
from quad_recording.run_files import SIGNALS_FILE, in_process_run

FIGURES = ("fig3_position", "fig4_position_errors", "fig5_attitude", "fig6_yaw_error", "fig7_control_inputs",
           "observer")
_DPI = 110


def load_log(path: str | Path) -> tuple[dict, str]:
    """(signal log, label) of a run, bag, MCAP file or exported ``.npz``."""
    path = Path(path)
    run_dir = in_process_run(path)
    if run_dir is not None:  # an in-process run: no bag, its signal log
        log, _ = load_log(run_dir / SIGNALS_FILE)
        return log, run_dir.name
    if path.suffix == ".npz" and path.is_file():
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = [name for name in SIGNALS if name not in data.files]
                if missing:
                    raise BagError(f"{path} holds no signal log (missing {', '.join(missing[:4])})")
                log = {name: np.asarray(data[name]) for name in SIGNALS}
        except (OSError, ValueError) as err:
            if isinstance(err, BagError):
                raise
            raise BagError(f"{path} is not a readable .npz archive: {err}") from None
        return log, path.stem
    log, context = load_signals(path)
    return log, context.label


def _figure(rows: int, title: str, dpi: int = _DPI):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, max(3.6, 1.9 * rows + 0.8)), dpi=dpi, layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return fig, axes


def _save(fig, out_dir: Path, name: str) -> Path:
    path = out_dir / f"{name}.png"
    fig.savefig(path)
    return path


def _draw(runs: list[tuple[dict, str]], out_dir: Path, title, dpi: int = _DPI) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    single = len(runs) == 1
    colors = [f"C{i % 10}" for i in range(len(runs))]
    written = []

    def label(base: str, run_label: str) -> str:
        return base if single else f"{base} ({run_label})"

    def tracking(name, panels, desired_name):
        fig, axes = _figure(len(panels), title(name), dpi)
        for ax, (actual, desired, unit) in zip(axes, panels):
            for (log, run_label), color in zip(runs, colors):
                ax.plot(log["t"], log[actual], color=color, lw=1.3, label=label(actual, run_label))
                ax.plot(log["t"], log[desired], color="k" if single else color, lw=1.0, ls="--",
                        label=label(f"{desired} ({desired_name})", run_label))
            ax.set_ylabel(f"{actual} [{unit}]")
            ax.legend(loc="best", fontsize="small")
        written.append(_save(fig, out_dir, name))

    def errors(name, panels):
        fig, axes = _figure(len(panels), title(name), dpi)
        for ax, (axis, unit) in zip(axes, panels):
            for (log, run_label), color in zip(runs, colors):
                ax.plot(log["t"], tracking_error(log, axis), color=color, lw=1.2, label=run_label)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_ylabel(f"e_{axis} [{unit}]")
            if not single:
                ax.legend(loc="best", fontsize="small")
        written.append(_save(fig, out_dir, name))

    tracking("fig3_position", [("x", "x_d", "m"), ("y", "y_d", "m"), ("z", "z_d", "m")], "reference")
    errors("fig4_position_errors", [("x", "m"), ("y", "m"), ("z", "m")])
    tracking("fig5_attitude", [("phi", "phi_d", "rad"), ("theta", "theta_d", "rad"), ("psi", "psi_d", "rad")],
             "desired")
    errors("fig6_yaw_error", [("psi", "rad")])

    fig, axes = _figure(4, title("fig7_control_inputs"), dpi)
    for ax, (u, unit) in zip(axes, [("u1", "N"), ("u2", "N"), ("u3", "N"), ("u4", "N m")]):
        for (log, run_label), color in zip(runs, colors):
            ax.plot(log["t"], log[u], color=color, lw=1.0, label=run_label)
        ax.set_ylabel(f"{u} [{unit}]")
        if not single:
            ax.legend(loc="best", fontsize="small")
    written.append(_save(fig, out_dir, "fig7_control_inputs"))

    fig, axes = _figure(3, title("observer"), dpi)
    for ax, axis in zip(axes, ("phi", "theta", "psi")):
        for (log, run_label), color in zip(runs, colors):
            ax.plot(log["t"], log[f"d_hat_{axis}"], color=color, lw=1.3, label=label(f"d_hat_{axis} (FDO)", run_label))
            ax.plot(log["t"], log[f"d_{axis}"], color="k" if single else color, lw=1.0, ls="--",
                    label=label(f"D_{axis} (true)", run_label))
        ax.set_ylabel(f"D_{axis} [rad/s^2]")
        ax.legend(loc="best", fontsize="small")
    written.append(_save(fig, out_dir, "observer"))
    return written


_TITLES = {
    "fig3_position": "Position tracking",
    "fig4_position_errors": "Position tracking errors",
    "fig5_attitude": "Attitude tracking",
    "fig6_yaw_error": "Yaw tracking error",
    "fig7_control_inputs": "Control inputs",
    "observer": "Disturbance observer: estimate vs true disturbance",
}


def _check(log: dict, label: str) -> None:
    if log["t"].size == 0:
        raise BagError(f"{label}: the signal log is empty: nothing to plot")


def plot_run(path: str | Path, out_dir: str | Path) -> list[Path]:
    """Write the figures of one run into ``out_dir`` (created); returns the PNG paths."""
    log, run_label = load_log(path)
    _check(log, run_label)
    return _draw([(log, run_label)], Path(out_dir), lambda name: f"{_TITLES[name]}: {run_label}")


def plot_overlay(paths: Sequence[str | Path], out_dir: str | Path, labels: Sequence[str] | None = None,
                 dpi: int = _DPI) -> list[Path]:
    """Write the figures with every run of ``paths`` overlaid; ``labels`` name them in the legends
    (default: each run's id); ``dpi`` sets the resolution (quad compare uses 100 for docs/figures)."""
    if not paths:
        raise BagError("no run to plot")
    if labels is not None and len(labels) != len(paths):
        raise BagError(f"{len(labels)} labels for {len(paths)} runs")
    runs = []
    for i, path in enumerate(paths):
        log, run_label = load_log(path)
        _check(log, run_label)
        runs.append((log, labels[i] if labels is not None else run_label))
    names = [r[1] for r in runs]
    if len(set(names)) != len(names):  # same run ids from different places: number them
        runs = [(log, f"{name} [{i + 1}]") for i, (log, name) in enumerate(runs)]
    return _draw(runs, Path(out_dir), lambda name: f"{_TITLES[name]}: " + " vs ".join(r[1] for r in runs), dpi)
