"""``quad tune``: tune one scheme's gains on a training distribution, with the same budget and the same
objective for every scheme (docs/tuning.md).

    quad tune SCHEME --distribution FILE --budget MEMBERS [--members-per-trial K] [--seed S]
              [--sampler tpe|cmaes] [--parallel P] [--duration S] [--range DIM=LOW:HIGH ...]
              [--out DIR] [--scheduler local|tcp://HOST:PORT | --in-process] [--workers W] [--quiet]

**Search.** Each scheme's search space is one table (:data:`SPACES`): per dimension a parameter of one
node (for a list parameter, the elements that share the value: x and y of a position gain, roll and
pitch of an attitude gain), a range within the parameter's validated bounds (checked at both ends
before anything runs) and a log or linear scale. Every dimension starts at the value the shipped
configuration gives with the scheme's preset (Table 1 for the proposed scheme, the paper-scenario
tuning of docs/tuning.md for the baselines): trial 0 flies that start point. Values are rounded to 4
significant digits before they fly, so the gains file holds exactly what was scored.

**Budget and members.** A trial flies the same ``K`` members (0 .. K-1) of the training distribution
(common random numbers: candidates are compared on identical conditions); a budget of N members is
N // K trials, the start point included. The budget counts simulated members, whatever the scheme.

**Objective** (:func:`member_cost`, lower is better), per member, then the mean over a trial's members:

    J = sum over x, y, z of RMSE / 1 cm  +  RMSE psi / 0.01 rad
        + W_EFFORT  * sum over u2, u3, u4 of RMS(u) / EFFORT_SCALE[u]
        + W_CHATTER * sum over u1..u4 of chattering(u) / CHATTER_SCALE[u]
    a member that broke a limit (or whose command went non-finite): J = COST_FAILED
    a member that lost track (graph.tracking.*): J as above + COST_LOST

RMSE after the settling window against the reference the controllers were given (quad_common.metrics);
RMS and chattering (total variation per second) of each input over the run. The scales are the order of
the proposed scheme's figures on the paper scenario (docs/tuning.md), so each effort or chattering term
is about W (0.1) for an input used like the proposed scheme uses it, against 1 per cm of RMSE. phi and
theta are not scored: their desired values are the cascade's own internal commands.

**Optimizer**: Optuna (TPE by default, CMA-ES with ``--sampler cmaes``), seeded. Each trial's sampler is
seeded from (seed, trial number), so a study resumed after an interruption asks exactly what the
uninterrupted study would have. The study lives in ``<out>/study.journal`` (Optuna's append-only
journal file): a rerun of the same command continues where it stopped (a trial that was in flight is
flown again; no completed trial is repeated), and a rerun with a larger ``--budget`` extends it.

**Evaluation** on the study engine (quad_studies.study: in-process, a LocalCluster or a scheduler), with
quad_studies.member_eval.fly_and_measure: one chunk per trial, its members batched per trajectory on the
batch simulator. Results depend on the job list only, so every engine gives the same trials.

**Outputs** in ``<out>`` (default ``runs/tune-<scheme>``): ``<scheme>.yaml`` (a ROS parameter file of the
best gains and the scheme's law selection: ``quad run --params FILE``, or as a ``--scenario``),
``convergence.png``, ``report.md`` and ``report.json`` (space, budget, seeds, every trial, the best).

Exit codes: 0 done; 2 bad input (nothing run); 3 interrupted or the engine failed (the journal keeps
every finished trial: rerun to resume).
"""

from __future__ import annotations

import datetime
import json
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from quad_bringup.graph_config import SCHEMES, ParameterLayer, RunConfig, load_run_config, parse_override, with_layer
from quad_common.params import ParameterError
from quad_studies.member_eval import AXES, fly_and_measure
from quad_studies.study import LOCAL, Job, StudyError, open_engine
from quad_studies.tune_space import SPACES, Dim, TuneError

JOURNAL = "study.journal"
STUDY_NAME = "quad-tune"
# Members per trial: 40, not fewer. With the same 2000-member budget, 250 trials x 8 members fit the 8
# conditions and lost more held-out members than 50 trials x 40 (docs/tuning.md, 2026-12-18).
DEFAULT_MEMBERS_PER_TRIAL = 40
SAMPLERS = ("tpe", "cmaes")
TPE_STARTUP_TRIALS = 8  # random trials before TPE models the history (the start point comes first)

# The objective's weights and scales (see the module docstring).
POSITION_SCALE_M = 0.01
YAW_SCALE_RAD = 0.01
W_EFFORT = 0.1
W_CHATTER = 0.1
EFFORT_SCALE = {"u2": 0.15, "u3": 0.25, "u4": 0.015}  # N, N, N m
CHATTER_SCALE = {"u1": 1.5, "u2": 8.0, "u3": 12.0, "u4": 0.1}  # per second
COST_FAILED = 1000.0
COST_LOST = 100.0


def round4(value: float) -> float:
    return float(f"{value:.4g}")  # what the gains file holds


# --- the objective ---------------------------------------------------------------------------------------


def member_cost(outcome: dict) -> float:
    """J of one member's outcome (quad_studies.member_eval); see the module docstring."""
    from quad_common.metrics import FLOWN, TRACKING_LOST

    if outcome["status"] not in FLOWN:
        return COST_FAILED
    rmse, effort, chatter = outcome["rmse"], outcome["effort_rms"], outcome["chattering"]
    j = sum(rmse[a] for a in ("x", "y", "z")) / POSITION_SCALE_M + rmse["psi"] / YAW_SCALE_RAD
    j += W_EFFORT * sum(effort[u] / s for u, s in EFFORT_SCALE.items())
    j += W_CHATTER * sum(chatter[u] / s for u, s in CHATTER_SCALE.items())
    if not math.isfinite(j):
        return COST_FAILED
    return j + (COST_LOST if outcome["status"] == TRACKING_LOST else 0.0)


def trial_summary(outcomes: list[dict]) -> dict:
    """The trial's cost (mean J) and what it is made of, for the report."""
    from quad_common.metrics import COMPLETED, FLOWN

    costs = [member_cost(o) for o in outcomes]
    flown = [o for o in outcomes if o["status"] in FLOWN]
    return {"cost": float(np.mean(costs)), "members": len(outcomes),
            "completed": sum(o["status"] == COMPLETED for o in outcomes),
            "failed": len(outcomes) - len(flown),
            "tracking_lost": len(flown) - sum(o["status"] == COMPLETED for o in outcomes),
            "mean_rmse": {a: (float(np.mean([o["rmse"][a] for o in flown])) if flown else None) for a in AXES}}


# --- the tuning --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Settings:
    scheme: str
    distribution: str  # resolved path
    distribution_seed: int
    budget: int
    members_per_trial: int
    seed: int
    sampler: str
    parallel: int
    duration_s: float | None
    space: tuple[Dim, ...]

    def identity(self) -> dict:
        """What a resumed study must share with the stored one (the budget may grow)."""
        return {"scheme": self.scheme, "distribution": self.distribution, "distribution_seed": self.distribution_seed,
                "members_per_trial": self.members_per_trial, "seed": self.seed, "sampler": self.sampler,
                "parallel": self.parallel, "duration_s": self.duration_s,
                "space": [[d.name, d.low, d.high, d.log] for d in self.space]}

    @property
    def trials(self) -> int:
        return self.budget // self.members_per_trial


def base_config(settings: Settings, scenario: str) -> RunConfig:
    overrides = [f"plant.duration_s={settings.duration_s!r}"] if settings.duration_s is not None else []
    return load_run_config(scenario, overrides, scheme=settings.scheme)


def gains_values(config: RunConfig, space: tuple[Dim, ...], point: dict[str, float]) -> dict[str, dict]:
    """node -> {param: value} of the tuned parameters at ``point`` (dimension name -> value)."""
    values = {d.node: {} for d in space}
    full = {node: dict(config.node(node)) for node in values}
    for d in space:
        d.apply(full, point[d.name])
        values[d.node][d.param] = full[d.node][d.param]
    return values


def gains_layer(config: RunConfig, settings: Settings, point: dict[str, float], source: str) -> ParameterLayer:
    """The scheme's law selection (its preset) and the tuned gains at ``point``, as one layer."""
    sections = gains_values(config, settings.space, point)
    for text in SCHEMES[settings.scheme]:
        node, param, value = parse_override(text)
        sections.setdefault(node, {})[param] = value
    return ParameterLayer(source, sections)


def check_space(config: RunConfig, settings: Settings) -> dict[str, float]:
    """Every range at both ends against the parameters' rules (the others at their start); returns the
    start point. Raises TuneError naming the dimension."""
    start = {d.name: d.start(config) for d in settings.space}
    for d in settings.space:
        if not (math.isfinite(d.low) and math.isfinite(d.high) and d.low < d.high):
            raise TuneError(f"search space: {d.name}: the range must be finite with low < high, got "
                            f"[{d.low:g}, {d.high:g}]")
        if d.log and d.low <= 0.0:
            raise TuneError(f"search space: {d.name}: a log-scale range needs low > 0, got [{d.low:g}, {d.high:g}]")
        if not d.low <= start[d.name] <= d.high:
            raise TuneError(f"search space: {d.name}: the start value {start[d.name]:g} (shipped configuration) lies "
                            f"outside the range [{d.low:g}, {d.high:g}]")
        for end in (d.low, d.high):
            try:
                with_layer(config, gains_layer(config, settings, {**start, d.name: end}, "the search space"))
            except ParameterError as err:
                raise TuneError(f"search space: {d.name}: the range end {end:g} is refused: {err}") from None
    return start


def with_ranges(space: tuple[Dim, ...], texts: list[str]) -> tuple[Dim, ...]:
    """The space with ``DIM=LOW:HIGH`` ranges replaced (``--range``)."""
    by_name = {d.name: d for d in space}
    for text in texts:
        name, _, bounds = text.partition("=")
        low, _, high = bounds.partition(":")
        if name not in by_name:
            raise TuneError(f"--range {text}: unknown dimension {name!r} (known: {', '.join(by_name)})")
        try:
            by_name[name] = replace(by_name[name], low=float(low), high=float(high))
        except ValueError:
            raise TuneError(f"--range {text}: must look like DIM=LOW:HIGH with numbers") from None
    return tuple(by_name[d.name] for d in space)


def trial_seed(seed: int, number: int) -> int:
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


def make_sampler(settings: Settings, number: int, start: dict[str, float]):
    import optuna

    seed = trial_seed(settings.seed, number)
    if settings.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(x0=start, seed=seed)
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=TPE_STARTUP_TRIALS, multivariate=True,
                                      constant_liar=True)


def suggest_point(trial, space: tuple[Dim, ...]) -> dict[str, float]:
    point = {}
    for d in space:
        value = trial.suggest_float(d.name, d.low, d.high, log=d.log)
        point[d.name] = min(max(round4(value), d.low), d.high)
    return point


def open_study(settings: Settings, out: Path):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(out / JOURNAL)))
    study = optuna.create_study(study_name=STUDY_NAME, storage=storage, direction="minimize", load_if_exists=True)
    stored = study.user_attrs.get("settings")
    if stored is None:
        study.set_user_attr("settings", settings.identity())
    elif stored != settings.identity():
        differ = sorted(k for k in settings.identity() if stored.get(k) != settings.identity()[k])
        raise TuneError(f"{out} holds a tuning with other settings ({', '.join(differ)} differ); rerun it with "
                        "the same ones to resume, or choose another --out")
    return study


def run_tuning(settings: Settings, dist, out: Path, engine, log=print, config: RunConfig | None = None):
    """Trials until the budget is spent (resuming what ``out`` holds); returns the study. ``config``: the
    base configuration (:func:`base_config`) when the caller has it (loading one costs a second here)."""
    from optuna.trial import TrialState

    config = base_config(settings, dist.scenario) if config is None else config
    start = check_space(config, settings)
    study = open_study(settings, out)
    members = list(range(settings.members_per_trial))
    layers = [dist.member_layer(m) for m in members]
    for layer in layers:  # a member the vehicle cannot fly stops the tuning before it starts
        with_layer(config, layer)
    if not study.trials:
        study.enqueue_trial(start)  # trial 0: the shipped gains
    while True:
        trials = study.get_trials(deepcopy=False)
        done = [t for t in trials if t.state == TrialState.COMPLETE]
        running = [t for t in trials if t.state == TrialState.RUNNING]
        if len(done) >= settings.trials and not running:
            return study
        batch = []  # (number, point): in-flight trials of an interrupted run first, then new ones
        for t in running:
            if all(d.name in t.params for d in settings.space):
                batch.append((t.number, {d.name: min(max(round4(t.params[d.name]), d.low), d.high)
                                         for d in settings.space}))
            else:  # interrupted while its values were being drawn: it cost nothing
                study.tell(t.number, state=TrialState.FAIL)
        while len(batch) < settings.parallel and len(done) + len(batch) < settings.trials:
            study.sampler = make_sampler(settings, len(study.trials), start)
            trial = study.ask()
            batch.append((trial.number, suggest_point(trial, settings.space)))
        if not batch:
            return study
        context = {f"trial-{n:05d}": with_layer(config, gains_layer(config, settings, p, f"trial {n}"))
                   for n, p in batch}
        items = [(Job(m, f"trial-{n:05d}"), layer) for n, _ in batch for m, layer in zip(members, layers)]
        started = time.monotonic()
        results = engine.map(fly_and_measure, context, items, chunk_size=len(members))
        wall = time.monotonic() - started
        for n, point in batch:
            summary = trial_summary([results[Job(m, f"trial-{n:05d}")] for m in members])
            # Kept with the study (public API; a trial's own attributes need its id): read by the report.
            study.set_user_attr(f"trial-{n:05d}", {**summary, "point": point, "wall_s": wall / len(batch)})
            study.tell(n, summary["cost"])
            log(f"trial {n}: J {summary['cost']:.4g} ({summary['failed']} failed, {summary['tracking_lost']} lost "
                f"of {summary['members']}); best J {study.best_value:.4g} (trial {study.best_trial.number})")


# --- outputs ---------------------------------------------------------------------------------------------


def completed_trials(study) -> list[dict]:
    """Every completed trial in order: number, cost, point and summary (from the study's records)."""
    from optuna.trial import TrialState

    out = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        record = study.user_attrs.get(f"trial-{t.number:05d}", {})
        out.append({"number": t.number, "cost": t.value, **record})
    return out


def gains_file_text(settings: Settings, config: RunConfig, best: dict, dist) -> str:
    from quad_common.params import dump_parameter_file

    layer = gains_layer(config, settings, best["point"], "best")
    head = (f"# quad tune {settings.scheme}: the best of {settings.trials} trials x {settings.members_per_trial} "
            f"members of {Path(settings.distribution).name} (seed {dist.seed}), sampler {settings.sampler}, seed "
            f"{settings.seed}; trial {best['number']}, mean J {best['cost']:.4g} (docs/tuning.md).\n"
            "# The scheme's law selection and its tuned gains; every other value as configured.\n"
            "# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).\n")
    return head + dump_parameter_file(layer.sections)


def plot_convergence(trials: list[dict], settings: Settings, path: Path) -> None:
    from matplotlib.figure import Figure

    members = np.arange(1, len(trials) + 1) * settings.members_per_trial
    costs = np.array([t["cost"] for t in trials])
    fig = Figure(figsize=(7.0, 4.0), dpi=110)
    ax = fig.add_subplot()
    ax.semilogy(members, costs, "o", ms=4, alpha=0.6, label="trial (mean J over its members)")
    ax.semilogy(members, np.minimum.accumulate(costs), "-", lw=2, label="best so far")
    ax.semilogy(members[:1], costs[:1], "s", ms=8, mfc="none", label="start (shipped gains)")
    ax.set_xlabel("members simulated")
    ax.set_ylabel("J (lower is better)")
    ax.set_title(f"quad tune {settings.scheme}: {Path(settings.distribution).name}, {settings.sampler}, "
                 f"seed {settings.seed}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def report(settings: Settings, config: RunConfig, start: dict, trials: list[dict], engine_name: str,
           wall_s: float) -> tuple[dict, str]:
    """(report.json content, report.md text)."""
    from quad_studies.results_doc import markdown_table

    best = min(trials, key=lambda t: (t["cost"], t["number"]))
    data = {"scheme": settings.scheme, "distribution": settings.distribution,
            "distribution_seed": settings.distribution_seed, "members": list(range(settings.members_per_trial)),
            "budget_members": settings.budget, "members_per_trial": settings.members_per_trial,
            "trials": len(trials), "members_simulated": len(trials) * settings.members_per_trial,
            "sampler": settings.sampler, "seed": settings.seed, "parallel": settings.parallel,
            "duration_s": settings.duration_s, "engine": engine_name, "wall_time_s_this_run": wall_s,
            "objective": {"position_scale_m": POSITION_SCALE_M, "yaw_scale_rad": YAW_SCALE_RAD, "w_effort": W_EFFORT,
                          "w_chatter": W_CHATTER, "effort_scale": EFFORT_SCALE, "chatter_scale": CHATTER_SCALE,
                          "cost_failed": COST_FAILED, "cost_lost": COST_LOST},
            "space": [{"name": d.name, "low": d.low, "high": d.high, "scale": "log" if d.log else "linear",
                       "start": start[d.name], "best": best["point"][d.name]} for d in settings.space],
            "start": trials[0], "best": best, "history": trials}
    rows = [[f"`{d.name}`", f"{d.low:g}", f"{d.high:g}", "log" if d.log else "linear", f"{start[d.name]:.4g}",
             f"{best['point'][d.name]:.4g}"] for d in settings.space]
    s0 = trials[0]

    def rmse_text(t):
        return ", ".join(f"{a} {1000 * t['mean_rmse'][a]:.2f}" if t["mean_rmse"][a] is not None else f"{a} -"
                         for a in ("x", "y", "z"))

    lines = [f"# quad tune {settings.scheme}", "",
             f"Distribution `{settings.distribution}` (seed {settings.distribution_seed}), members "
             f"0..{settings.members_per_trial - 1} in every trial; budget {settings.budget} members = "
             f"{settings.trials} trials x {settings.members_per_trial}; "
             f"{len(trials)} trials done ({len(trials) * settings.members_per_trial} members simulated). Sampler "
             f"{settings.sampler}, seed {settings.seed}, {settings.parallel} trial(s) at a time"
             + (f", duration {settings.duration_s:g} s" if settings.duration_s is not None else "")
             + f"; engine {engine_name}.",
             "", "Objective: mean over a trial's members of J (quad_studies.tune.member_cost; docs/tuning.md).", "",
             f"Start (trial 0, shipped gains): J {s0['cost']:.4g}; {s0['failed']} failed, {s0['tracking_lost']} lost; "
             f"mean RMSE [mm] {rmse_text(s0)}.",
             f"Best (trial {best['number']}): J {best['cost']:.4g}; {best['failed']} failed, "
             f"{best['tracking_lost']} lost; "
             f"mean RMSE [mm] {rmse_text(best)}.", "",
             markdown_table(["dimension", "low", "high", "scale", "start", "best"], rows), "",
             "History (J per trial, in order): " + " ".join(f"{t['cost']:.4g}" for t in trials), ""]
    return data, "\n".join(lines)


def write_outputs(settings: Settings, dist, out: Path, study, engine_name: str, wall_s: float,
                  config: RunConfig) -> dict:
    from quad_studies.member_study import _finite_or_none
    from quad_studies.results_doc import write_atomically

    start = {d.name: d.start(config) for d in settings.space}
    trials = completed_trials(study)
    data, text = report(settings, config, start, trials, engine_name, wall_s)
    data["generated_utc"] = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M")
    gains_path = out / f"{settings.scheme}.yaml"
    write_atomically(gains_path, gains_file_text(settings, config, data["best"], dist))
    write_atomically(out / "report.json", json.dumps(_finite_or_none(data), indent=2) + "\n")
    write_atomically(out / "report.md", text)
    tmp = out / "convergence.tmp.png"
    plot_convergence(trials, settings, tmp)
    tmp.replace(out / "convergence.png")
    return data


# --- the command -----------------------------------------------------------------------------------------


def settings_from_args(args) -> tuple[Settings, object]:
    from quad_bringup.distribution import load_distribution

    if args.budget < 1:
        raise TuneError(f"--budget must be >= 1 member, got {args.budget}")
    if args.members_per_trial < 1:
        raise TuneError(f"--members-per-trial must be >= 1, got {args.members_per_trial}")
    if args.budget < args.members_per_trial:
        raise TuneError(f"--budget ({args.budget}) must cover at least one trial of --members-per-trial "
                        f"({args.members_per_trial}) members")
    if args.parallel < 1:
        raise TuneError(f"--parallel must be >= 1, got {args.parallel}")
    if not 0 <= args.seed < 2**32:
        raise TuneError(f"--seed must be in [0, 2^32), got {args.seed}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise TuneError(f"--duration must be a positive number of seconds, got {args.duration!r}")
    dist = load_distribution(args.distribution)
    space = with_ranges(SPACES[args.scheme], args.range)
    settings = Settings(args.scheme, str(Path(args.distribution).resolve()), dist.seed, args.budget,
                        args.members_per_trial, args.seed, args.sampler, args.parallel, args.duration, space)
    return settings, dist


def cmd_tune(args) -> int:
    out = Path(args.out) if args.out else Path("runs") / f"tune-{args.scheme}"

    def log(text):
        if not args.quiet:
            print(text, file=sys.stderr, flush=True)

    try:
        settings, dist = settings_from_args(args)
        config = base_config(settings, dist.scenario)
        check_space(config, settings)  # before anything is created
        if out.exists() and not out.is_dir():
            raise TuneError(f"--out {out} exists and is not a directory")
        out.mkdir(parents=True, exist_ok=True)
        open_study(settings, out)  # settings that differ from a stored tuning: refused before anything runs
    except (TuneError, ParameterError) as err:
        print(f"quad: error: {err}", file=sys.stderr)
        return 2
    scheduler = None if args.in_process else args.scheduler
    started = time.monotonic()
    try:
        with open_engine(scheduler, args.workers, connect_timeout_s=args.connect_timeout) as engine:
            log(f"quad tune {settings.scheme}: {settings.trials} trials x {settings.members_per_trial} members on "
                f"{engine.name}; study in {out / JOURNAL}")
            study = run_tuning(settings, dist, out, engine, log, config)
            engine_name = engine.name
    except StudyError as err:
        print(f"quad: error: {err}; the finished trials are kept in {out / JOURNAL}: rerun to resume",
              file=sys.stderr)
        return 2 if "cannot reach the Dask scheduler" in str(err) else 3
    except KeyboardInterrupt:
        print(f"\nquad tune: interrupted; the finished trials are kept in {out / JOURNAL}: rerun the same command "
              "to resume", file=sys.stderr)
        return 3
    data = write_outputs(settings, dist, out, study, engine_name, time.monotonic() - started, config)
    best = data["best"]
    print(f"quad tune {settings.scheme}: best trial {best['number']} of {data['trials']}, J {best['cost']:.4g} "
          f"(start {data['start']['cost']:.4g}); wrote {out / (settings.scheme + '.yaml')}, report.md, report.json, "
          "convergence.png")
    return 0


def add_commands(subparsers) -> None:
    """Register ``tune`` on ``quad``'s subparsers."""
    p = subparsers.add_parser("tune", help="tune one scheme's gains on a scenario distribution (Optuna)")
    p.add_argument("scheme", choices=list(SPACES), help=f"the scheme to tune ({', '.join(SPACES)})")
    p.add_argument("--distribution", required=True, metavar="FILE", help="the training distribution (YAML)")
    p.add_argument("--budget", type=int, required=True, metavar="MEMBERS",
                   help="members to simulate in all (trials x members per trial)")
    p.add_argument("--members-per-trial", type=int, default=DEFAULT_MEMBERS_PER_TRIAL, metavar="K",
                   help=f"members 0..K-1 fly in every trial (default {DEFAULT_MEMBERS_PER_TRIAL})")
    p.add_argument("--seed", type=int, default=0, help="the optimizer's seed (default 0)")
    p.add_argument("--sampler", choices=SAMPLERS, default="tpe", help="Optuna sampler (default tpe)")
    p.add_argument("--parallel", type=int, default=1, metavar="P",
                   help="trials evaluated at a time (part of the settings: results depend on it; default 1)")
    p.add_argument("--duration", type=float, default=None, help="override the scenario's duration [s]")
    p.add_argument("--range", action="append", default=[], metavar="DIM=LOW:HIGH",
                   help="replace a dimension's range (names as in the report); repeatable")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="where the study journal and the outputs go (default runs/tune-SCHEME); an existing "
                        "tuning there is resumed")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=LOCAL, metavar="ADDR",
                       help="'local' (a LocalCluster, the default) or a scheduler's address, tcp://HOST:PORT")
    where.add_argument("--in-process", action="store_true", help="no Dask: every trial in this process")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores, at most 4)")
    p.add_argument("--connect-timeout", type=float, default=10.0, help="seconds to reach the scheduler")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(handler=cmd_tune)
