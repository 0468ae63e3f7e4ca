"""Mutation check: apply one-line bugs one at a time and make sure the related tests catch each.

Each :class:`Mutant` is a textual patch of one file under ``planner/`` (the original text must
occur exactly once) and the tests that claim to guard that behaviour. The tree is copied to a
temporary folder (``planner/``, ``tests/``, ``problems/``, ``pyproject.toml``), so other work in
the repository is never touched; the copy first runs the tests unmutated (they must pass), then
once per mutant with the patch applied. A mutant is *killed* when its tests fail.

Usage::

    python scripts/mutants.py [--only NAME ...] [--slow] [--keep]

Prints one row per mutant and the kill rate; exit status 0 when every applicable mutant is
killed.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: What the temporary copy holds (relative to the repository).
COPIED = ("planner", "tests", "problems", "pyproject.toml")
#: pytest's exit status when every test passed.
PYTEST_OK = 0
#: pytest's exit status when some test failed.
PYTEST_FAILED = 1

log = logging.getLogger("mutants")


@dataclass(frozen=True)
class Mutant:
    """One bug: replace ``old`` (exactly once in ``file``) by ``new``; ``tests`` must catch it."""

    name: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]


MUTANTS: tuple[Mutant, ...] = (
    Mutant("shortcut: _select skips the joint-subset coverage check", "planner/post/shortcut.py",
           "            if not (after[needed] > 0).all():\n                continue\n",
           "            pass\n",
           ("tests/post/test_mutants_shortcut.py",)),
    Mutant("rewire: the re-parented subtree drops its own seen bits", "planner/inspection/inspection_tree.py",
           "stack.append((c, b | seen_of[c]))", "stack.append((c, b))",
           ("tests/inspection/test_mutants_rewire.py",)),
    Mutant("check_path: the goal counts if ANY waypoint reaches it", "planner/core/pathcheck.py",
           "goal = bool(len(configs)) and self._reaches_goal(configs[-1])",
           "goal = bool(len(configs)) and any(self._reaches_goal(q) for q in configs)",
           ("tests/core/test_pathcheck.py",)),
    Mutant("validity: the batch joint-limit check skips the last joint", "planner/core/validity.py",
           "ok &= ((q >= self._lo) & (q <= self._hi)).all(axis=1)",
           "ok &= ((q[:, :-1] >= self._lo[:-1]) & (q[:, :-1] <= self._hi[:-1])).all(axis=1)",
           ("tests/core/test_mutants_limits.py",)),
    Mutant("validity: first_problem's joint-limit check skips the last joint", "planner/core/validity.py",
           "for j, (v, lim) in enumerate(zip(q, self.arm.joint_limits)):",
           "for j, (v, lim) in enumerate(zip(q[:-1], self.arm.joint_limits)):",
           ("tests/core/test_mutants_limits.py",)),
    Mutant("course loader: the WIDTH/HEIGHT > 1 check removed", "planner/files/problem_file.py",
           "    if width <= 1 or height <= 1:\n", "    if False:\n",
           ("tests/files/test_problem_file.py",)),
)


def copy_tree(dest: Path) -> None:
    """Copy :data:`COPIED` from the repository into ``dest`` (no caches)."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache", ".hypothesis")
    for name in COPIED:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        else:
            shutil.copy2(src, dest / name)


def run_tests(root: Path, tests: Sequence[str], slow: bool = False) -> tuple[int, float]:
    """Run ``tests`` in the copy at ``root`` (its ``planner`` first on the path; without ``slow``
    the tests marked slow are left out): exit status, seconds."""
    env = dict(os.environ, PYTHONPATH=str(root), PYTHONDONTWRITEBYTECODE="1")
    select = [] if slow else ["-m", "not slow"]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *select, *tests],
                          cwd=root, env=env, capture_output=True, text=True, check=False)
    if proc.returncode not in (PYTEST_OK, PYTEST_FAILED):
        log.warning("pytest exit %d in %s:\n%s", proc.returncode, root, proc.stdout[-2000:] + proc.stderr[-2000:])
    return proc.returncode, time.perf_counter() - t0


def apply(root: Path, mutant: Mutant) -> str | None:
    """Patch the copy; the original text, or ``None`` when the patch does not apply."""
    path = root / mutant.file
    text = path.read_text()
    if text.count(mutant.old) != 1:
        return None
    path.write_text(text.replace(mutant.old, mutant.new))
    return text


def check_mutant(root: Path, mutant: Mutant, slow: bool = False) -> tuple[str, float]:
    """``killed``, ``SURVIVED``, ``not applicable`` or ``error (exit N)``, and the test time."""
    original = apply(root, mutant)
    if original is None:
        return "not applicable", 0.0
    try:
        code, seconds = run_tests(root, mutant.tests, slow)
    finally:
        (root / mutant.file).write_text(original)
    if code == PYTEST_FAILED:
        return "killed", seconds
    if code == PYTEST_OK:
        return "SURVIVED", seconds
    return f"error (exit {code})", seconds


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", default=None, help="run the mutants whose name contains one of these")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copy")
    parser.add_argument("--slow", action="store_true", help="also run the tests marked slow")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    chosen = [m for m in MUTANTS if args.only is None or any(s in m.name for s in args.only)]
    root = Path(tempfile.mkdtemp(prefix="mutants-"))
    try:
        copy_tree(root)
        baseline_tests = sorted({t for m in chosen for t in m.tests})
        code, seconds = run_tests(root, baseline_tests, args.slow)
        if code != PYTEST_OK:
            print(f"the unmutated tests fail (exit {code}); fix them first: {' '.join(baseline_tests)}")
            return 2
        print(f"baseline: {len(baseline_tests)} test files pass unmutated ({seconds:.1f} s)")
        rows = [(m, *check_mutant(root, m, args.slow)) for m in chosen]
    finally:
        if args.keep:
            print(f"copy kept in {root}")
        else:
            shutil.rmtree(root, ignore_errors=True)
    width = max(len(m.name) for m in chosen)
    print(f"{'mutant'.ljust(width)}  {'result':<16} {'s':>6}  tests")
    for m, verdict, seconds in rows:
        print(f"{m.name.ljust(width)}  {verdict:<16} {seconds:6.1f}  {' '.join(m.tests)}")
    applicable = [r for r in rows if r[1] != "not applicable"]
    killed = sum(1 for r in applicable if r[1] == "killed")
    print(f"kill rate: {killed}/{len(applicable)} ({len(rows) - len(applicable)} not applicable)")
    return 0 if killed == len(applicable) else 1


if __name__ == "__main__":
    sys.exit(main())
