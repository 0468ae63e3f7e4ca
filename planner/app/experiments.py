"""Experiments: many seeds x settings x problems, run in worker processes, re-checked, summarised.

A *setting* is a planner kind plus an options mapping (what
:func:`planner.app.registry.run_planner` takes). :func:`make_grid` builds the settings of a grid
of option values; :func:`run_experiments` runs every problem x setting x seed, each in its own
call to the planner function, in ``workers`` processes. Every run's path is **re-checked** by
the independent checker (:func:`planner.core.pathcheck.check_path`): a record's ``valid``,
``goal_reached``, ``coverage``, ``cost`` and ``success`` come from the checker, never from the
planner's own bookkeeping (the planner's claim is kept as ``status``).

The rest turns records into data: :func:`summarise` (success rate, mean, standard deviation
and median of time and cost), :func:`success_curve`, :func:`cost_curve`, :func:`scatter`;
:func:`write_outputs` writes ``runs.jsonl``, one ``<problem>_<setting>_summary.txt`` per
setting, ``summary.txt`` (all settings in one table) and the plots (via :mod:`planner.app.viz`),
every file atomically.

Runs are deterministic given their seed: with an iteration budget (and a time budget that
does not bind) the records are identical for any number of workers except ``time_s``.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import math
import multiprocessing as mp
import os
import re
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.app.pipeline import PlannerFn, plan
from planner.app.registry import run_planner
from planner.core.problem import Problem
from planner.files.atomic import write_text_atomic
from planner.files.problem_file import load_problem

log = logging.getLogger(__name__)


#: Environment variables pinning numerical libraries to one thread in worker processes.
SINGLE_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: Points of the time axis of success and cost curves.
CURVE_POINTS = 200
#: Name of the per-run records file.
RUNS_FILE = "runs.jsonl"


# ---------------------------------------------------------------------- settings
@dataclass(frozen=True)
class Setting:
    """A planner kind and the options given to it (apart from the common budgets).

    Attributes
    ----------
    planner
        Planner kind, as the registry spells it (e.g. ``"rrt"``, ``"ompl:RRTConnect"``).
    options
        ``(name, value)`` pairs, sorted by name; JSON-ready values.
    """

    planner: str
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "options", tuple(sorted(dict(self.options).items())))

    @property
    def label(self) -> str:
        """Readable name, e.g. ``rrt,extend=e2,goal_bias=0.05``."""
        return ",".join([self.planner, *(f"{k}={_fmt_value(v)}" for k, v in self.options)])

    def options_with(self, budget: Mapping[str, Any]) -> dict[str, Any]:
        """The options mapping of a run: the budget, overridden by this setting's options."""
        return {**budget, **dict(self.options)}


def _fmt_value(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def slugify(label: str) -> str:
    """A setting label made safe in a file name (``ompl:RRT`` becomes ``ompl-RRT``)."""
    return re.sub(r"[^A-Za-z0-9._,=+-]", "-", label)


def make_grid(planners: Sequence[str], axes: Mapping[str, Sequence[Any]],
              accepts: Callable[[str], Collection[str]] | None = None) -> list[Setting]:
    """Settings of a grid: every planner x every combination of the axes it accepts.

    Parameters
    ----------
    planners
        Planner kinds.
    axes
        Option name -> the values to try, e.g. ``{"extend": ["e1", "e2"], "goal_bias": [0.05,
        0.2]}``.
    accepts
        The option names a planner kind accepts (default: the registry's
        :func:`planner.app.registry.option_names`). An axis a planner does not accept is not varied
        for it (RRT-Connect has no goal bias: one setting, not two copies).

    Returns
    -------
    list[Setting]
        In planner order, then in the order of the axes' values; no duplicates.
    """
    if accepts is None:
        from planner.app.registry import option_names as accepts
    out: list[Setting] = []
    for kind in planners:
        known = set(accepts(kind))
        names = [k for k, values in axes.items() if k in known and len(values)]
        for combo in itertools.product(*(axes[k] for k in names)):
            setting = Setting(kind, tuple(zip(names, combo)))
            if setting not in out:
                out.append(setting)
    return out


def unused_axes(planners: Sequence[str], axes: Mapping[str, Sequence[Any]],
                accepts: Callable[[str], Collection[str]] | None = None) -> list[str]:
    """Axes that no planner of ``planners`` accepts (most likely a misspelt option name)."""
    if accepts is None:
        from planner.app.registry import option_names as accepts
    known = set().union(*(set(accepts(k)) for k in planners)) if planners else set()
    return [k for k in axes if k not in known]


def parse_option_axis(text: str) -> tuple[str, list[Any]]:
    """Parse ``NAME=V1[,V2...]`` into the option name and its values.

    Each value is read as JSON when it is valid JSON (``0.5``, ``10``, ``true``), else kept as
    a string (``e2``, ``ompl:RRT``).

    Raises
    ------
    ValueError
        No ``=``, an empty name or no values.
    """
    name, sep, rest = text.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or not name:
        raise ValueError(f"expected NAME=V1[,V2...], got {text!r}")
    values = [v.strip() for v in rest.split(",") if v.strip()]
    if not values:
        raise ValueError(f"no values given for option {name!r}")
    return name, [_json_or_text(v) for v in values]


def _json_or_text(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


# ---------------------------------------------------------------------- running
@dataclass(frozen=True)
class RunSpec:
    """One run: problem file, setting, seed and the budget options shared by every setting."""

    index: int
    problem_file: str
    setting: Setting
    seed: int
    budget: tuple[tuple[str, Any], ...] = ()
    post: str | None = None


_WORKER_PLANNER: PlannerFn | None = None
_PROBLEM_CACHE: dict[str, Problem] = {}


def _init_worker(planner_fn: PlannerFn | None) -> None:
    global _WORKER_PLANNER
    _WORKER_PLANNER = planner_fn


def _problem(path: str) -> Problem:
    if path not in _PROBLEM_CACHE:
        _PROBLEM_CACHE[path] = load_problem(path)
    return _PROBLEM_CACHE[path]


def _run_spec(spec: RunSpec) -> dict[str, Any]:
    fn = _WORKER_PLANNER or run_planner
    return run_one(_problem(spec.problem_file), spec.setting, spec.seed, dict(spec.budget), fn,
                   index=spec.index, problem_file=spec.problem_file, post=spec.post)


def run_one(problem: Problem, setting: Setting, seed: int, budget: Mapping[str, Any],
            planner_fn: PlannerFn, *, index: int = 0, problem_file: str = "",
            post: str | None = None) -> dict[str, Any]:
    """Run one :func:`planner.app.pipeline.plan` call; returns the JSON-ready record.

    ``success`` is decided by :func:`planner.core.pathcheck.check_path` alone (see
    :attr:`planner.app.pipeline.Outcome.success`): the path is valid, reaches the goal (if the
    problem has one) and reaches the target coverage (if it has points). ``status`` is what the
    planner claimed; ``agrees`` says whether the claim (solved or not) matches the checker.
    ``post`` is the post-processing method (``None``: the planner's own path is judged).
    """
    options = setting.options_with(budget)
    out = plan(problem, setting.planner, options, seed, post=post, planner_fn=planner_fn)
    result, report = out.result, out.check
    record: dict[str, Any] = {
        "index": index,
        "problem": problem.name,
        "problem_file": problem_file or problem.source,
        "setting": setting.label,
        "planner": setting.planner,
        "options": options,
        "seed": seed,
        "status": result.status.value,
        "reason": result.reason,
        "iterations": int(result.iterations),
        "tree_size": int(result.tree_size),
        "time_s": float(result.time_s),
        "n_waypoints": len(result.path),
        "target_coverage": out.target,
    }
    if post is not None:
        record.update(post=post, raw_cost=out.raw_cost,
                      post_time_s=None if out.smoothing is None else out.smoothing.time_s)
    if report is not None:
        record.update(valid=report.valid, goal_reached=report.goal_reached,
                      coverage=report.coverage, cost=report.cost, cost_cspace=report.cost_cspace,
                      check_problem=report.problems[0] if report.problems else None)
    else:
        record.update(valid=False, goal_reached=None if problem.goal is None else False,
                      coverage=None if out.target is None else 0.0, cost=None, cost_cspace=None,
                      check_problem="no path")
    record["success"] = out.success
    record["agrees"] = out.agrees
    return record


def make_specs(problem_files: Sequence[str | Path], settings: Sequence[Setting],
               seeds: Sequence[int], budget: Mapping[str, Any] | None = None,
               post: str | None = None) -> list[RunSpec]:
    """Every problem x setting x seed, in that order (``post``: the post-processing method of every run)."""
    frozen_budget = tuple(sorted((budget or {}).items()))
    combos = itertools.product(problem_files, settings, seeds)
    return [RunSpec(i, str(p), s, int(seed), frozen_budget, post) for i, (p, s, seed) in enumerate(combos)]


@contextlib.contextmanager
def _single_threaded_env() -> Iterator[None]:
    """Set :data:`SINGLE_THREAD_ENV` to 1 while worker processes start (they inherit it)."""
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update({k: "1" for k in SINGLE_THREAD_ENV})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def run_experiments(specs: Sequence[RunSpec], workers: int | None = None,
                    planner_fn: PlannerFn | None = None,
                    progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Run every spec and return the records in spec order.

    Parameters
    ----------
    specs
        From :func:`make_specs`.
    workers
        Worker processes (default: all cores). ``1`` runs in this process. Workers are started
        with ``spawn`` (no state inherited from the caller) and one thread each.
    planner_fn
        The planner function (default :func:`planner.app.registry.run_planner`); must be picklable
        (a module-level function) when ``workers > 1``.
    progress
        Called as ``progress(done, total)`` after every finished run.
    """
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    total = len(specs)
    records: list[dict[str, Any]] = []
    if workers == 1 or total <= 1:
        _init_worker(planner_fn)
        try:
            for spec in specs:
                records.append(_run_spec(spec))
                if progress:
                    progress(len(records), total)
        finally:
            _init_worker(None)
    else:
        ctx = mp.get_context("spawn")
        with _single_threaded_env():
            pool = ctx.Pool(min(workers, total), initializer=_init_worker, initargs=(planner_fn,))
        with pool:
            for rec in pool.imap_unordered(_run_spec, specs):
                records.append(rec)
                if progress:
                    progress(len(records), total)
    records.sort(key=lambda r: r["index"])
    return records


# ---------------------------------------------------------------------- statistics
@dataclass(frozen=True)
class Stats:
    """Mean, sample standard deviation, median, min and max of ``n`` values (``nan`` if none)."""

    n: int
    mean: float
    sd: float
    median: float
    min: float
    max: float

    @classmethod
    def of(cls, values: Sequence[float]) -> Stats:
        v = np.asarray(values, dtype=float)
        if len(v) == 0:
            return cls(0, *(math.nan,) * 5)
        sd = float(v.std(ddof=1)) if len(v) > 1 else 0.0
        return cls(len(v), float(v.mean()), sd, float(np.median(v)), float(v.min()), float(v.max()))

    def text(self, digits: int) -> str:
        """``mean ± sd (sd), median m`` or ``-`` without values."""
        if self.n == 0:
            return "-"
        return f"mean {self.mean:.{digits}f} ± {self.sd:.{digits}f} (sd), median {self.median:.{digits}f}"


@dataclass(frozen=True)
class Summary:
    """Figures of one problem x setting.

    Attributes
    ----------
    time
        Planning time of every run (seconds), solved or not.
    time_solved
        Planning time of the successful runs.
    cost
        Joints-metric cost of the successful runs (workspace units), from the checker.
    disagreements
        Runs whose planner status (solved or not) differs from the checker's verdict.
    """

    problem: str
    problem_file: str
    setting: str
    runs: int
    successes: int
    time: Stats
    time_solved: Stats
    cost: Stats
    disagreements: int
    seeds: tuple[int, ...] = field(default=())
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        """Fraction of runs that the checker accepted."""
        return self.successes / self.runs if self.runs else math.nan

    def text(self) -> str:
        """The ``<problem>_<setting>_summary.txt`` contents."""
        seeds = _seed_text(self.seeds)
        lines = [
            f"problem        {self.problem} ({self.problem_file})",
            f"setting        {self.setting}",
            f"options        {json.dumps(self.options, sort_keys=True)}",
            f"runs           {self.runs} (seeds {seeds})",
            f"success        {self.successes}/{self.runs} = {100 * self.success_rate:.1f} %"
            "  (re-checked: valid path, goal reached, target coverage reached)",
            f"time [s]       {self.time.text(3)}  (all runs)",
            f"time [s]       {self.time_solved.text(3)}  (successful runs)",
            f"cost [joints]  {self.cost.text(1)}  (successful runs)",
            f"disagreements  {self.disagreements}  (planner's status vs the checker)",
        ]
        return "\n".join(lines) + "\n"


def _seed_text(seeds: Sequence[int]) -> str:
    s = sorted(seeds)
    if s and s == list(range(s[0], s[-1] + 1)):
        return f"{s[0]}..{s[-1]}"
    return ", ".join(map(str, s))


def group(records: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], list[Mapping[str, Any]]]:
    """Records by ``(problem, setting)``, in first-seen order."""
    out: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in records:
        out.setdefault((r["problem"], r["setting"]), []).append(r)
    return out


def summarise(records: Sequence[Mapping[str, Any]]) -> list[Summary]:
    """One :class:`Summary` per problem x setting, in the records' order."""
    out = []
    for (prob, setting), runs in group(records).items():
        ok = [r for r in runs if r["success"]]
        out.append(Summary(
            problem=prob,
            problem_file=str(runs[0]["problem_file"]),
            setting=setting,
            runs=len(runs),
            successes=len(ok),
            time=Stats.of([r["time_s"] for r in runs]),
            time_solved=Stats.of([r["time_s"] for r in ok]),
            cost=Stats.of([r["cost"] for r in ok]),
            disagreements=sum(not r["agrees"] for r in runs),
            seeds=tuple(r["seed"] for r in runs),
            options=dict(runs[0]["options"]),
        ))
    return out


def summary_table(summaries: Sequence[Summary]) -> str:
    """All summaries as one fixed-width table (success, median/mean time, median/mean cost)."""
    head = ("problem", "setting", "success", "median t [s]", "mean t [s]", "median cost",
            "mean cost")
    rows = [head]
    for s in summaries:
        rows.append((s.problem, s.setting, f"{s.successes}/{s.runs}", _num(s.time.median, 3),
                     _num(s.time.mean, 3), _num(s.cost.median, 1), _num(s.cost.mean, 1)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
             for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines) + "\n"


def _num(value: float, digits: int) -> str:
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


def time_grid(records: Sequence[Mapping[str, Any]], points: int = CURVE_POINTS) -> np.ndarray:
    """Log-spaced time limits (seconds) spanning the records' planning times."""
    t = np.array([r["time_s"] for r in records], dtype=float)
    t = t[t > 0.0]
    if len(t) == 0:
        return np.array([1e-3, 1.0])
    lo, hi = t.min() / 1.5, t.max() * 1.5
    return np.geomspace(lo, hi, points)


def success_curve(runs: Sequence[Mapping[str, Any]], times: np.ndarray) -> np.ndarray:
    """Fraction of ``runs`` successful within each time limit of ``times``."""
    solved = np.sort([r["time_s"] for r in runs if r["success"]])
    return np.searchsorted(solved, times, side="right") / max(len(runs), 1)


def cost_curve(runs: Sequence[Mapping[str, Any]], times: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, 25th and 75th percentile of the cost of the runs successful within each limit.

    ``nan`` where no run has succeeded yet.
    """
    ok = sorted((r["time_s"], r["cost"]) for r in runs if r["success"])
    med, lo, hi = (np.full(len(times), math.nan) for _ in range(3))
    t_ok = np.array([t for t, _ in ok])
    costs = np.array([c for _, c in ok])
    for i, t in enumerate(times):
        sel = costs[: np.searchsorted(t_ok, t, side="right")]
        if len(sel):
            lo[i], med[i], hi[i] = np.percentile(sel, [25, 50, 75])
    return med, lo, hi


def scatter(runs: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """Planning time and cost of the successful runs."""
    ok = [r for r in runs if r["success"]]
    return (np.array([r["time_s"] for r in ok], dtype=float),
            np.array([r["cost"] for r in ok], dtype=float))


# ---------------------------------------------------------------------- files
def records_jsonl(records: Sequence[Mapping[str, Any]]) -> str:
    """One JSON object per line."""
    return "".join(json.dumps(r, sort_keys=True, allow_nan=False) + "\n" for r in records)


def read_records(path: str | Path) -> list[dict[str, Any]]:
    """Read a ``runs.jsonl`` file."""
    with open(path) as fh:
        return [json.loads(line) for line in fh if line.strip()]


def write_outputs(out_dir: str | Path, records: Sequence[Mapping[str, Any]],
                  plots: bool = True) -> list[Path]:
    """Write the records, the summaries and (optionally) the plots into ``out_dir``.

    Files: ``runs.jsonl``; ``<problem>_<setting>_summary.txt`` per problem x setting;
    ``summary.txt`` (one table); per problem ``<problem>_success_vs_time.png``,
    ``<problem>_cost_vs_time.png`` and ``<problem>_time_vs_cost.png``. Returns the paths.
    """
    out_dir = Path(out_dir)
    written = [out_dir / RUNS_FILE]
    write_text_atomic(written[0], records_jsonl(records))
    summaries = summarise(records)
    for s in summaries:
        path = out_dir / f"{s.problem}_{slugify(s.setting)}_summary.txt"
        write_text_atomic(path, s.text())
        written.append(path)
    write_text_atomic(out_dir / "summary.txt", summary_table(summaries))
    written.append(out_dir / "summary.txt")
    if plots:
        from planner.app import viz

        by_problem: dict[str, dict[str, list[Mapping[str, Any]]]] = {}
        for (prob, setting), runs in group(records).items():
            by_problem.setdefault(prob, {})[setting] = runs
        for prob, settings in by_problem.items():
            times = time_grid([r for runs in settings.values() for r in runs])
            success = {k: (times, success_curve(v, times)) for k, v in settings.items()}
            cost = {k: (times, *cost_curve(v, times)) for k, v in settings.items()}
            points = {k: scatter(v) for k, v in settings.items()}
            written += viz.save_experiment_plots(out_dir / f"{prob}_", success, cost, points,
                                                 title=prob)
    return written
