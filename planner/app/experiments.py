"""Experiments: many seeds x settings x problems, run anywhere, re-checked, streamed, summarised.

A *setting* is a planner kind plus an options mapping (what
:func:`planner.app.registry.run_planner` takes). :func:`make_grid` builds the settings of a grid
of option values; :func:`make_specs` every problem x setting x seed; :func:`run_experiments`
runs them on a :mod:`planner.app.runners` runner: in this process, a local process pool or a
Dask cluster. Each run is one :func:`planner.app.pipeline.plan` call whose path is **re-checked**
by the independent checker (:func:`planner.core.pathcheck.check_path`): a record's ``valid``,
``goal_reached``, ``coverage``, ``cost`` and ``success`` come from the checker, never from the
planner's own bookkeeping (the planner's claim is kept as ``status``).

Problems travel to the workers by content (the problem file's JSON text), so workers need no
shared filesystem. Records stream to ``runs.jsonl`` as runs finish
(:class:`planner.app.records.RecordLog`); a second call into the same log skips the runs already
there (and re-runs those recorded as ``error``). A run whose worker dies twice, or that raises,
is recorded with ``status: "error"`` and the reason: never silently missing.

The rest turns records into data: :func:`summarise` (success rate, mean, standard deviation
and median of time and cost, CPU time), :func:`success_curve`, :func:`cost_curve`,
:func:`scatter`, :func:`progress_curves` (coverage and cost over time of anytime inspection
runs); :func:`write_outputs` writes one ``<problem>_<setting>_summary.txt`` per setting,
``summary.txt`` (all settings in one table, optionally with time ratios to a baseline setting)
and the plots (via :mod:`planner.app.viz`), every file atomically.

Runs are deterministic given their seed: with an iteration budget (and a time budget that
does not bind) the records are identical on any runner except their timing and place fields
(:func:`planner.app.records.comparable`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
import re
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from planner.app import records as rec
from planner.app.pipeline import Outcome, PlannerFn, plan
from planner.app.records import RUNS_FILE, read_records, records_jsonl  # noqa: F401 - re-exported
from planner.app.registry import run_planner
from planner.app.runners import Failed, Runner, SequentialRunner, Stop, make_runner, single_threaded, where
from planner.core.problem import Problem
from planner.core.result import Tree
from planner.files.atomic import atomic_output, write_text_atomic
from planner.files.problem_file import load_problem, problem_from_dict

log = logging.getLogger(__name__)


#: Points of the time axis of success, cost and progress curves.
CURVE_POINTS = 200
#: Seeds per setting whose path and trees are kept for the "example trees" figures.
EXAMPLE_RUNS = 3
#: Folder (inside the output folder) holding the kept example runs.
EXAMPLES_DIR = "examples"
#: Characters of the problem digest stored in every record.
DIGEST_CHARS = 16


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
    """One run: problem (by content), setting, seed and the budget options shared by every setting.

    Attributes
    ----------
    problem_text
        The problem file's JSON text: what travels to a worker.
    problem_digest
        Short SHA-256 of ``problem_text``: resuming refuses a log of another problem's runs.
    example
        Keep this run's path and search trees (for the example-trees figures).
    """

    index: int
    problem_file: str
    setting: Setting
    seed: int
    budget: tuple[tuple[str, Any], ...] = ()
    post: str | None = None
    problem_name: str = ""
    problem_text: str = ""
    problem_digest: str = ""
    example: bool = False

    @property
    def key(self) -> rec.RunKey:
        """``(problem, setting, seed)``, as :func:`planner.app.records.run_key` gives it."""
        return (self.problem_name, self.setting.label, self.seed)


@dataclass(frozen=True)
class Task:
    """What a worker gets: a spec and the planner function (``None``: the registry's)."""

    spec: RunSpec
    planner_fn: PlannerFn | None = None


@dataclass(frozen=True)
class TaskResult:
    """What a worker returns: the record, and the path and trees of an example run."""

    record: dict[str, Any]
    path: np.ndarray | None = None
    trees: tuple[Tree, ...] = ()


_PROBLEM_CACHE: dict[str, Problem] = {}


def spec_problem(spec: RunSpec) -> Problem:
    """The spec's problem, parsed from its text once per process (by digest)."""
    if not spec.problem_text:
        return load_problem(spec.problem_file)
    if spec.problem_digest not in _PROBLEM_CACHE:
        data = json.loads(spec.problem_text)
        _PROBLEM_CACHE[spec.problem_digest] = problem_from_dict(
            data, source=spec.problem_file, default_name=Path(spec.problem_file).stem)
    return _PROBLEM_CACHE[spec.problem_digest]


def execute(task: Task) -> TaskResult:
    """Run one task (in a worker process): plan, re-check, build the record."""
    single_threaded()
    spec = task.spec
    cpu0 = time.process_time()
    record, out = run_outcome(spec_problem(spec), spec.setting, spec.seed, dict(spec.budget),
                              task.planner_fn or run_planner, index=spec.index,
                              problem_file=spec.problem_file, post=spec.post)
    record["cpu_s"] = time.process_time() - cpu0
    record["worker"], record["host"] = where()
    record["problem_digest"] = spec.problem_digest
    if not spec.example:
        return TaskResult(record)
    return TaskResult(record, np.asarray(out.result.path, dtype=float), tuple(out.result.trees))


def run_one(problem: Problem, setting: Setting, seed: int, budget: Mapping[str, Any],
            planner_fn: PlannerFn, *, index: int = 0, problem_file: str = "",
            post: str | None = None) -> dict[str, Any]:
    """Run one :func:`planner.app.pipeline.plan` call; returns the JSON-ready record.

    ``success`` is decided by :func:`planner.core.pathcheck.check_path` alone (see
    :attr:`planner.app.pipeline.Outcome.success`): the path is valid, reaches the goal (if the
    problem has one) and reaches the target coverage (if it has points). ``status`` is what the
    planner claimed; ``agrees`` says whether the claim (solved or not) matches the checker.
    ``post`` is the post-processing method (``None``: the planner's own path is judged).
    ``progress`` is the planner's anytime log (``[[t_s, coverage, cost], ...]``) when it keeps
    one, ``first_solution_s`` its time to a first solution when it reports one.
    """
    return run_outcome(problem, setting, seed, budget, planner_fn, index=index,
                       problem_file=problem_file, post=post)[0]


def run_outcome(problem: Problem, setting: Setting, seed: int, budget: Mapping[str, Any],
                planner_fn: PlannerFn, *, index: int = 0, problem_file: str = "",
                post: str | None = None) -> tuple[dict[str, Any], Outcome]:
    """:func:`run_one`'s record and the :class:`~planner.app.pipeline.Outcome` it came from."""
    options = setting.options_with(budget)
    out = plan(problem, setting.planner, options, seed, post=post, planner_fn=planner_fn)
    result = out.result
    record: dict[str, Any] = {
        "index": index, "problem": problem.name, "problem_file": problem_file or problem.source,
        "setting": setting.label, "planner": setting.planner, "options": options, "seed": seed,
        "status": result.status.value, "reason": result.reason,
        "iterations": int(result.iterations), "tree_size": int(result.tree_size),
        "time_s": float(result.time_s), "n_waypoints": len(result.path),
        "target_coverage": out.target, "post": post,
        "progress": result.extra.get("progress"),
        "first_solution_s": result.extra.get("first_solution_s"),
    }
    if post is not None:
        record.update(raw_cost=out.raw_cost,
                      post_time_s=None if out.smoothing is None else out.smoothing.time_s)
    record.update(_check_fields(problem, out))
    record["success"] = out.success
    record["agrees"] = out.agrees
    return record, out


def _check_fields(problem: Problem, out: Outcome) -> dict[str, Any]:
    """The checker's verdict as record fields."""
    report = out.check
    if report is None:
        return {"valid": False, "goal_reached": None if problem.goal is None else False,
                "coverage": None if out.target is None else 0.0, "cost": None, "cost_cspace": None,
                "check_problem": "no path"}
    return {"valid": report.valid, "goal_reached": report.goal_reached, "coverage": report.coverage,
            "cost": report.cost, "cost_cspace": report.cost_cspace,
            "check_problem": report.problems[0] if report.problems else None}


def error_record(spec: RunSpec, reason: str) -> dict[str, Any]:
    """The record of a run that could not finish: ``status: "error"`` and the reason."""
    return {
        "index": spec.index, "problem": spec.problem_name, "problem_file": spec.problem_file,
        "setting": spec.setting.label, "planner": spec.setting.planner,
        "options": spec.setting.options_with(dict(spec.budget)), "seed": spec.seed,
        "status": rec.ERROR_STATUS, "reason": reason, "post": spec.post,
        "problem_digest": spec.problem_digest, "time_s": None, "valid": False, "cost": None,
        "success": False, "agrees": True, "worker": None, "host": None,
    }


def problem_digest(text: str) -> str:
    """Short SHA-256 of a problem file's text."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:DIGEST_CHARS]


def make_specs(problem_files: Sequence[str | Path], settings: Sequence[Setting],
               seeds: Sequence[int], budget: Mapping[str, Any] | None = None,
               post: str | None = None, examples: int = 0) -> list[RunSpec]:
    """Every problem x setting x seed, in that order.

    Each problem file is read (and validated) once here; its text goes into every spec.
    ``post`` is the post-processing method of every run; the first ``examples`` seeds of every
    problem x setting keep their path and trees.
    """
    frozen_budget = tuple(sorted((budget or {}).items()))
    contents = {}
    for p in dict.fromkeys(str(p) for p in problem_files):
        text = Path(p).read_text(encoding="utf-8")
        contents[p] = (load_problem(p).name, text, problem_digest(text))
    keep = set(list(seeds)[:examples])
    combos = itertools.product((str(p) for p in problem_files), settings, seeds)
    return [RunSpec(i, p, s, int(seed), frozen_budget, post, *contents[p], example=int(seed) in keep)
            for i, (p, s, seed) in enumerate(combos)]


def combine_specs(*grids: Sequence[RunSpec]) -> list[RunSpec]:
    """Several grids' specs as one grid: duplicate runs dropped, indices renumbered.

    A run (problem, setting, seed) that two grids share is kept once, where it first appears
    (e.g. the default setting of an ablation that the main grid already runs).

    Raises
    ------
    ValueError
        Two specs of one run key differ in budget, post-processing or problem content.
    """
    out: dict[rec.RunKey, RunSpec] = {}
    for spec in itertools.chain(*grids):
        found = out.get(spec.key)
        if found is None:
            out[spec.key] = replace(spec, index=len(out))
        elif (found.budget, found.post, found.problem_digest) != (spec.budget, spec.post, spec.problem_digest):
            raise ValueError(f"run {spec.key} appears twice with another budget, post or problem")
    return list(out.values())


@dataclass(frozen=True)
class GridProgress:
    """Where a grid stands, for a progress line.

    Attributes
    ----------
    done
        Runs finished in this call (records written).
    total
        Runs to do in this call (the grid less the runs skipped).
    successes, errors
        Of the ``done`` runs: accepted by the checker; recorded as ``error``.
    skipped
        Runs of the grid already recorded in the log (not run again).
    workers
        Worker processes of the runner now.
    """

    done: int
    total: int
    successes: int
    errors: int
    skipped: int
    workers: int


class GridRun:
    """One call of :func:`run_experiments`: resume from the log, run the rest, stream records.

    Parameters
    ----------
    specs
        From :func:`make_specs`.
    runner
        Where to run (already started).
    planner_fn
        The planner function (default :func:`planner.app.registry.run_planner`); picklable (a
        module-level function) for runners in other processes.
    log
        The open record log (``None``: keep records in memory only).
    examples_dir
        Where example runs' paths and trees go (``None``: drop them).
    """

    def __init__(self, specs: Sequence[RunSpec], runner: Runner, planner_fn: PlannerFn | None,
                 log: rec.RecordLog | None, examples_dir: Path | None = None) -> None:
        self.specs, self.runner, self.planner_fn = list(specs), runner, planner_fn
        self.log, self.examples_dir = log, examples_dir
        self.records: dict[rec.RunKey, dict[str, Any]] = {}
        self.todo: list[RunSpec] = list(specs)
        self.skipped = 0
        self.successes = self.errors = self.done = 0

    def resume(self) -> None:
        """Take the log's records of this grid; refuse a log of other options or problems.

        Raises
        ------
        ValueError
            A recorded run of the same key was made with other options, post-processing or
            problem content.
        """
        if self.log is None:
            return
        old = rec.latest(self.log.existing())
        todo = []
        for spec in self.specs:
            found = old.get(spec.key)
            if found is None or rec.is_error(found):
                todo.append(spec)
                continue
            diff = rec.incompatible(found, error_record(spec, ""))
            if diff is not None:
                raise ValueError(f"{self.log.path} already holds run {spec.key} with another {diff}; "
                                 "use another output folder")
            self.records[spec.key] = dict(found)
        self.skipped = len(self.specs) - len(todo)
        self.todo = todo

    def progress(self) -> GridProgress:
        """The state now."""
        return GridProgress(self.done, len(self.todo), self.successes, self.errors, self.skipped,
                            self.runner.workers)

    def run(self, progress: Callable[[GridProgress], None] | None, stop: Stop | None) -> None:
        """Run the specs still to do; every finished run is recorded (and logged) at once."""
        tasks = [Task(s, self.planner_fn) for s in self.todo]
        if progress:
            progress(self.progress())
        for i, outcome in self.runner.map(execute, tasks, stop):
            self.finish(self.todo[i], outcome)
            if progress:
                progress(self.progress())

    def finish(self, spec: RunSpec, outcome: TaskResult | Failed) -> None:
        """Record one finished (or failed) run."""
        if isinstance(outcome, Failed):
            record = error_record(spec, outcome.reason)
            log.warning("run %s recorded as error: %s", spec.key, outcome.reason)
        else:
            record = outcome.record
            if spec.example and self.examples_dir is not None:
                save_example(self.examples_dir, record, outcome.path, outcome.trees)
        self.records[spec.key] = record
        if self.log is not None:
            self.log.append(record)
        self.done += 1
        self.successes += bool(record["success"])
        self.errors += rec.is_error(record)

    def ordered(self) -> list[dict[str, Any]]:
        """The grid's records so far, in spec order."""
        return [self.records[s.key] for s in self.specs if s.key in self.records]


def run_experiments(specs: Sequence[RunSpec], workers: int | None = None,
                    planner_fn: PlannerFn | None = None,
                    progress: Callable[[GridProgress], None] | None = None, *,
                    runner: Runner | None = None, out_dir: str | Path | None = None,
                    stop: Stop | None = None) -> list[dict[str, Any]]:
    """Run every spec and return the records in spec order.

    Parameters
    ----------
    specs
        From :func:`make_specs`.
    workers
        Local worker processes when no ``runner`` is given (default: all cores; ``1`` runs in
        this process). Workers are spawned (no state inherited) and single-threaded.
    planner_fn
        The planner function (default :func:`planner.app.registry.run_planner`); must be picklable
        (a module-level function) for runners in other processes.
    progress
        Called with a :class:`GridProgress` before the first run and after every finished run.
    runner
        A started :mod:`planner.app.runners` runner (e.g. a :class:`~planner.app.runners.DaskRunner`);
        the caller closes it.
    out_dir
        Stream the records to ``out_dir/runs.jsonl`` (and keep example runs in
        ``out_dir/examples``); runs already recorded there are skipped, not re-run.
    stop
        Set it (from a signal handler) to stop early: unfinished runs are abandoned, the
        records of finished runs are returned (and logged).

    Raises
    ------
    ValueError
        ``out_dir`` holds runs of the same keys made with other options or problem contents.
    """
    own = runner is None
    if runner is None:
        workers = default_workers() if workers is None else workers
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        runner = SequentialRunner() if len(specs) <= 1 else make_runner(None, min(workers, len(specs)))
    record_log = None if out_dir is None else rec.RecordLog(Path(out_dir) / RUNS_FILE)
    grid = GridRun(specs, runner, planner_fn, record_log,
                   None if out_dir is None else Path(out_dir) / EXAMPLES_DIR)
    grid.resume()
    try:
        if record_log is not None:
            record_log.open()
        grid.run(progress, stop)
    finally:
        if record_log is not None:
            record_log.close()
        if own:
            runner.close()
    return grid.ordered()


def default_workers() -> int:
    """All cores this process may use."""
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


# ---------------------------------------------------------------------- example runs
def example_file(examples_dir: Path, problem: str, setting: str, seed: int) -> Path:
    """Where the path and trees of one example run are kept."""
    return examples_dir / f"{problem}_{slugify(setting)}_seed{seed}.npz"


def save_example(examples_dir: Path, record: Mapping[str, Any], path: np.ndarray | None,
                 trees: Sequence[Tree]) -> Path:
    """Keep an example run's path and trees (``.npz``, written atomically)."""
    out = example_file(examples_dir, record["problem"], record["setting"], record["seed"])
    arrays: dict[str, np.ndarray] = {"path": np.zeros((0, 0)) if path is None else np.asarray(path, float)}
    for k, tree in enumerate(trees):
        arrays[f"tree{k}_configs"] = np.asarray(tree.configs, dtype=float)
        arrays[f"tree{k}_parents"] = np.asarray(tree.parents, dtype=np.int64)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(out) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return out


def load_example(file: Path) -> tuple[np.ndarray, tuple[Tree, ...]]:
    """The path and trees kept by :func:`save_example`."""
    with np.load(file) as data:
        trees = []
        k = 0
        while f"tree{k}_configs" in data:
            trees.append(Tree(data[f"tree{k}_configs"], data[f"tree{k}_parents"]))
            k += 1
        return data["path"], tuple(trees)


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
        v = np.asarray([x for x in values if x is not None], dtype=float)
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
        Planning time of every finished run (seconds), solved or not (``error`` runs excluded).
    time_solved
        Planning time of the successful runs.
    cpu
        CPU time of every finished run in its worker (planning and re-check, seconds); no
        values for records made without it.
    cost
        Cost of the successful runs in the problem's metric, from the checker.
    first
        Time to the first path at the target of the successful runs (seconds): the planner's
        ``first_solution_s`` where it records one (an anytime planner that then keeps
        improving), else its planning time.
    anytime
        Whether some run recorded a ``first_solution_s``.
    coverage_at
        ``(t, median coverage)`` pairs: the median over finished runs of the coverage of each
        run's best path ``t`` seconds into the run (:func:`progress_values`); empty unless
        :func:`summarise` was asked for times.
    disagreements
        Runs whose planner status (solved or not) differs from the checker's verdict.
    errors
        Runs recorded as ``error`` (their worker died twice, or they raised).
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
    errors: int = 0
    cpu: Stats = field(default_factory=lambda: Stats.of([]))
    first: Stats = field(default_factory=lambda: Stats.of([]))
    anytime: bool = False
    coverage_at: tuple[tuple[float, float], ...] = ()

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
            f"cpu [s]        {self.cpu.text(3)}  (all runs, planning and re-check)",
            f"cost           {self.cost.text(1)}  (successful runs, the problem's metric)",
            f"disagreements  {self.disagreements}  (planner's status vs the checker)",
            f"errors         {self.errors}  (runs that could not finish; see 'reason' in {RUNS_FILE})",
        ]
        if self.anytime:
            lines.insert(7, f"first path [s] {self.first.text(3)}  (successful runs, to the first path at the target)")
        lines += [f"coverage@{t:g}s  median {c:.3f}  (best path {t:g} s into the run)" for t, c in self.coverage_at]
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


def summarise(records: Sequence[Mapping[str, Any]], coverage_at: Sequence[float] = ()) -> list[Summary]:
    """One :class:`Summary` per problem x setting, in the records' order.

    Parameters
    ----------
    records
        Run records (:func:`run_one`).
    coverage_at
        Times into a run (seconds) at which to take the median coverage of the runs' best
        paths (:attr:`Summary.coverage_at`; the anytime figure of inspection planners).
    """
    out = []
    times = np.asarray(coverage_at, dtype=float)
    for (prob, setting), runs in group(records).items():
        ok = [r for r in runs if r["success"]]
        finished = [r for r in runs if not rec.is_error(r)]
        at: tuple[tuple[float, float], ...] = ()
        if len(times) and finished:
            cov = np.median(progress_values(finished, times)[0], axis=0)
            at = tuple(zip(times.tolist(), cov.tolist()))
        out.append(Summary(
            problem=prob,
            problem_file=str(runs[0]["problem_file"]),
            setting=setting,
            runs=len(runs),
            successes=len(ok),
            time=Stats.of([r["time_s"] for r in finished]),
            time_solved=Stats.of([r["time_s"] for r in ok]),
            cost=Stats.of([r["cost"] for r in ok]),
            disagreements=sum(not r["agrees"] for r in runs),
            seeds=tuple(r["seed"] for r in runs),
            options=dict(runs[0]["options"]),
            errors=len(runs) - len(finished),
            cpu=Stats.of([r.get("cpu_s") for r in finished]),
            first=Stats.of([_first_solution(r) for r in ok]),
            anytime=any(r.get("first_solution_s") is not None for r in runs),
            coverage_at=at,
        ))
    return out


def _first_solution(record: Mapping[str, Any]) -> float:
    """A successful run's time to its first path at the target (seconds)."""
    first = record.get("first_solution_s")
    return float(record["time_s"] if first is None else first)


def summary_table(summaries: Sequence[Summary], baseline: str | None = None) -> str:
    """All summaries as one fixed-width table.

    Columns: success; median, mean and max time (all finished runs, seconds); median CPU time;
    with a ``baseline`` setting label ``t/<baseline>``: a setting's median time over the
    baseline's on the same problem, measured in the same grid; median and mean cost (successful
    runs); when some run records its time to a first solution (anytime planners), the median
    and max of that time (successful runs; the planning time of runs without one); the median
    coverage at each time of :attr:`Summary.coverage_at` (``cov@Ts``); disagreements between
    planner and checker; errors.
    """
    columns = _table_columns(summaries, baseline)
    rows = [tuple(name for name, _ in columns)]
    rows += [tuple(cell(s) for _, cell in columns) for s in summaries]
    widths = [max(len(r[i]) for r in rows) for i in range(len(columns))]
    lines = ["  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
             for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines) + "\n"


Column = tuple[str, Callable[[Summary], str]]


def _table_columns(summaries: Sequence[Summary], baseline: str | None) -> list[Column]:
    """``(heading, cell of a summary)`` of every column of :func:`summary_table`."""
    columns: list[Column] = [
        ("problem", lambda s: s.problem), ("setting", lambda s: s.setting),
        ("success", lambda s: f"{s.successes}/{s.runs}"),
        ("median t [s]", lambda s: _num(s.time.median, 3)), ("mean t [s]", lambda s: _num(s.time.mean, 3)),
        ("max t [s]", lambda s: _num(s.time.max, 3)), ("median cpu [s]", lambda s: _num(s.cpu.median, 3)),
    ]
    if baseline is not None:
        base = {s.problem: s.time.median for s in summaries if s.setting == baseline}

        def ratio(s: Summary) -> str:
            ref = base.get(s.problem, math.nan)
            return _num(s.time.median / ref if ref > 0 else math.nan, 2)

        columns.append((f"t/{baseline}", ratio))
    columns += [("median cost", lambda s: _num(s.cost.median, 1)), ("mean cost", lambda s: _num(s.cost.mean, 1))]
    if any(s.anytime for s in summaries):
        columns += [("median 1st [s]", lambda s: _num(s.first.median, 3)),
                    ("max 1st [s]", lambda s: _num(s.first.max, 3))]
    times = dict.fromkeys(t for s in summaries for t, _ in s.coverage_at)
    for t in times:
        columns.append((f"cov@{t:g}s", lambda s, t=t: _num(dict(s.coverage_at).get(t, math.nan), 2)))
    columns += [("disagree", lambda s: str(s.disagreements)), ("errors", lambda s: str(s.errors))]
    return columns


def _num(value: float, digits: int) -> str:
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


def time_grid(records: Sequence[Mapping[str, Any]], points: int = CURVE_POINTS) -> np.ndarray:
    """Log-spaced time limits (seconds) spanning the records' planning times."""
    t = np.array([r["time_s"] for r in records if r.get("time_s") is not None], dtype=float)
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


def has_progress(runs: Sequence[Mapping[str, Any]]) -> bool:
    """Whether some run carries an anytime inspection log (``progress`` with coverages)."""
    return any(r.get("progress") and r["progress"][0][1] is not None for r in runs)


def progress_values(runs: Sequence[Mapping[str, Any]], times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coverage and cost of each run's best path at each time ``(R, T)``.

    A run's value at ``t`` is that of its last ``progress`` entry at or before ``t``; before
    its first entry its coverage is 0 and its cost ``nan`` (no path yet). A run without a
    ``progress`` log contributes its final coverage and cost from its planning time on.
    """
    cov = np.zeros((len(runs), len(times)))
    cost = np.full((len(runs), len(times)), math.nan)
    for i, r in enumerate(runs):
        log_ = r.get("progress") or ([[r["time_s"], r.get("coverage"), r.get("cost")]]
                                     if r.get("time_s") is not None and r.get("cost") is not None else [])
        if not log_:
            continue
        t = np.array([e[0] for e in log_], dtype=float)
        k = np.searchsorted(t, times, side="right") - 1
        has = k >= 0
        cov[i, has] = np.array([e[1] or 0.0 for e in log_], dtype=float)[k[has]]
        cost[i, has] = np.array([e[2] for e in log_], dtype=float)[k[has]]
    return cov, cost


def band(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, 25th and 75th percentile over runs (axis 0) of ``(R, T)`` values; ``nan`` ignored."""
    out = np.full((3, values.shape[1]), math.nan)
    finite = np.isfinite(values).any(axis=0)
    if finite.any():
        out[:, finite] = np.nanpercentile(values[:, finite], [50, 25, 75], axis=0)
    return out[0], out[1], out[2]


def progress_curves(runs: Sequence[Mapping[str, Any]], times: np.ndarray
                    ) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """``(median, q25, q75)`` over seeds of coverage and of cost (of the runs with a path) at each time."""
    cov, cost = progress_values(runs, times)
    return band(cov), band(cost)


def progress_time_grid(records: Sequence[Mapping[str, Any]], points: int = CURVE_POINTS) -> np.ndarray:
    """Linear times (seconds) from 0 to the longest run (anytime curves read best on a linear axis)."""
    t = [r["time_s"] for r in records if r.get("time_s") is not None]
    t += [e[0] for r in records for e in (r.get("progress") or [])]
    return np.linspace(0.0, max(max(t, default=0.0), 1e-3) * 1.02, points)


# ---------------------------------------------------------------------- files
def write_outputs(out_dir: str | Path, records: Sequence[Mapping[str, Any]], plots: bool = True,
                  *, write_runs: bool = True, baseline: str | None = None) -> list[Path]:
    """Write the records, the summaries and (optionally) the plots into ``out_dir``.

    Files: ``runs.jsonl`` (unless ``write_runs`` is false: :func:`run_experiments` streamed
    it already); ``<problem>_<setting>_summary.txt`` per problem x setting; ``summary.txt``
    (one table); per problem ``<problem>_success_vs_time.png``, ``<problem>_cost_vs_time.png``
    and ``<problem>_time_vs_cost.png``; for anytime inspection runs also
    ``<problem>_coverage_over_time.png`` and ``<problem>_cost_over_time.png``; per setting with
    kept example runs ``<problem>_<setting>_trees.png``. Returns the paths.
    """
    out_dir = Path(out_dir)
    written = []
    if write_runs:
        written.append(out_dir / RUNS_FILE)
        write_text_atomic(written[0], records_jsonl(records))
    summaries = summarise(records)
    for s in summaries:
        path = out_dir / f"{s.problem}_{slugify(s.setting)}_summary.txt"
        write_text_atomic(path, s.text())
        written.append(path)
    write_text_atomic(out_dir / "summary.txt", summary_table(summaries, baseline))
    written.append(out_dir / "summary.txt")
    if plots:
        written += write_plots(out_dir, records)
    return written


def write_plots(out_dir: Path, records: Sequence[Mapping[str, Any]]) -> list[Path]:
    """The per-problem plots and the per-setting example-tree figures (see :func:`write_outputs`)."""
    from planner.app import viz

    written: list[Path] = []
    by_problem: dict[str, dict[str, list[Mapping[str, Any]]]] = {}
    for (prob, setting), runs in group(records).items():
        by_problem.setdefault(prob, {})[setting] = [r for r in runs if not rec.is_error(r)]
    for prob, settings in by_problem.items():
        times = time_grid([r for runs in settings.values() for r in runs])
        success = {k: (times, success_curve(v, times)) for k, v in settings.items()}
        cost = {k: (times, *cost_curve(v, times)) for k, v in settings.items()}
        points = {k: scatter(v) for k, v in settings.items()}
        written += viz.save_experiment_plots(out_dir / f"{prob}_", success, cost, points, title=prob)
        anytime = {k: v for k, v in settings.items() if has_progress(v)}
        if anytime:
            t = progress_time_grid([r for v in anytime.values() for r in v])
            curves = {k: (t, *progress_curves(v, t)) for k, v in anytime.items()}
            written += viz.save_progress_plots(out_dir / f"{prob}_", curves, title=prob)
        written += _example_figures(out_dir, prob, settings)
    return written


def _example_figures(out_dir: Path, prob: str, settings: Mapping[str, Sequence[Mapping[str, Any]]]
                     ) -> list[Path]:
    """``<problem>_<setting>_trees.png`` for every setting with kept example runs."""
    from planner.app import viz

    written = []
    for setting, runs in settings.items():
        kept = [(r, example_file(out_dir / EXAMPLES_DIR, prob, setting, r["seed"])) for r in runs]
        kept = [(r, f) for r, f in kept if f.is_file()][:EXAMPLE_RUNS]
        if not kept:
            continue
        problem = load_problem(kept[0][0]["problem_file"])
        panels = [(r, *load_example(f)) for r, f in kept]
        path = out_dir / f"{prob}_{slugify(setting)}_trees.png"
        viz.save_example_trees(problem, panels, path, title=f"{prob}: {setting}")
        written.append(path)
    return written
