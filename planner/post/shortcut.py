"""Coverage-preserving shortcutting of arm paths.

A path is a sequence of waypoints ``(N, n)`` joined by straight joint-space motions (see
:mod:`planner.core.motion_check`). Shortcutting replaces a stretch of the path by something shorter in the
problem's cost metric (:attr:`planner.core.problem.Problem.cost_metric`: ``joints``, ``cspace`` or
``ee``) and keeps the change only when

* every new motion is certified collision-free (all candidates of a round are checked in one
  :meth:`planner.core.motion_check.MotionChecker.motions_valid` call);
* the set of inspection points seen from the waypoints does not shrink: a point is kept as long as
  some waypoint still sees it, so a waypoint that alone sees a point is never removed;
* the first and the last waypoint stay as they are (the goal stays reached).

Three kinds of edit, all expressed as one *candidate* type (a stretch from a point ``A`` on segment
``a`` to a point ``B`` on segment ``b > a``):

* full shortcut: ``A -> B`` directly, dropping the waypoints between (with ``A``, ``B`` snapped to
  waypoints this is vertex reduction);
* partial shortcut: only a joint subset moves straight from ``A`` to ``B``; the other joints keep
  their old values at the waypoints in between (useful when one joint detours and the others must
  not);
* greedy: from each waypoint, the farthest later waypoint reachable by one valid motion;
* pull (``pull_share``): one interior waypoint moves toward the straight motion between its
  neighbours — either straight toward its projection on it, or along the null space of the
  camera pose (end-effector position and heading, so what it sees barely changes) followed by one
  Newton step back to its old pose; interior waypoints are drawn in proportion to their detour
  (the cost of their two motions minus the direct motion's).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from planner.core.arm import Arm
from planner.core.budget import Deadline, resolve
from planner.core.checks import require_counts
from planner.core.metrics import Metric, interpolate, joint_delta, joints_distance_from_positions, normalise
from planner.core.problem import Problem

log = logging.getLogger(__name__)

#: A shortcut must shorten the path by more than this (the metric's unit) to be taken; keeps
#: round-off from driving endless zero-gain edits.
MIN_GAIN = 1e-6
#: Interior states of every candidate motion checked (validity only) before the certified check.
SCREEN_STATES = 4
#: Greedy shortcutting tries targets at these offsets ahead, then doubles (waypoints).
_GREEDY_FIRST_OFFSETS = (2, 3, 4, 6)
#: Pull edits move a waypoint a fraction ``2 ** -u`` of the way, ``u`` uniform in ``[0, this]``.
PULL_OCTAVES = 4.0
#: Share of the pull edits that move in the null space of the camera pose (the rest move straight).
PULL_NULL_SHARE = 0.5


@dataclass(frozen=True)
class ShortcutOptions:
    """Options of :func:`shortcut_path`.

    Attributes
    ----------
    max_rounds
        Budget of random rounds (each round proposes ``batch`` candidates and checks their
        motions in one call).
    batch
        Candidates per random round.
    patience
        Stop after this many consecutive rounds that shortened the path by less than
        ``min_improvement`` of its cost.
    min_improvement
        Relative cost decrease (fraction) under which a round counts as not improving.
    partial_share
        Fraction of the candidates of a round that are partial shortcuts (``[0, 1]``).
    vertex_share
        Fraction of the full shortcuts whose ends snap to waypoints (vertex reduction).
    greedy
        Run greedy passes (before and after the random rounds).
    max_time_s
        Wall-clock cap (seconds) of all passes together: no greedy step and no random round
        starts after it (nor after the caller's deadline). The rounds bound the work first.
    pull_share
        Fraction of the candidates of a round that are pull edits (``[0, 1]``; taken before the
        partial and full shortcuts share the rest).
    """

    max_rounds: int = 200
    batch: int = 48
    patience: int = 12
    min_improvement: float = 1e-3
    partial_share: float = 0.3
    vertex_share: float = 0.3
    greedy: bool = True
    max_time_s: float = 5.0
    pull_share: float = 0.0

    def __post_init__(self) -> None:
        require_counts(self, ("max_rounds",), 0)
        require_counts(self, ("batch", "patience"), 1)
        if not 0.0 <= self.min_improvement < 1.0:
            raise ValueError(f"min_improvement must be a fraction in [0, 1), got {self.min_improvement}")
        for name in ("partial_share", "vertex_share", "pull_share"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a fraction in [0, 1], got {v}")
        if not self.max_time_s > 0.0:
            raise ValueError(f"max_time_s must be a positive number of seconds, got {self.max_time_s}")


@dataclass(frozen=True)
class ShortcutStats:
    """What :func:`shortcut_path` did.

    Attributes
    ----------
    rounds
        Random rounds run.
    accepted
        Edits applied (greedy and random).
    motions_checked
        Candidate motions sent to the motion checker.
    budget_hit
        Whether the time cap or the caller's deadline cut the passes short.
    """

    rounds: int
    accepted: int
    motions_checked: int
    budget_hit: bool = False


# ---------------------------------------------------------------------- working path
class _WorkPath:
    """A path with the per-waypoint data shortcutting needs (positions, seen points, costs in
    the problem's metric)."""

    def __init__(self, problem: Problem, q: np.ndarray, seen: np.ndarray | None = None) -> None:
        self.problem = problem
        self.q = np.asarray(q, dtype=float)
        self.pos = problem.arm.joint_positions(self.q)
        if seen is None:
            seen = _seen(problem, self.q)
        self.seen = seen
        self.seg = _step_cost(problem, self.q[:-1], self.q[1:], self.pos[:-1], self.pos[1:])
        self.count = self.seen.sum(axis=0)
        # prefix[k] = points seen by waypoints 0..k-1, summed
        self.prefix = np.concatenate((np.zeros((1, seen.shape[1]), dtype=int), np.cumsum(seen, axis=0)))
        self.seg_prefix = np.concatenate(([0.0], np.cumsum(self.seg)))

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def cost(self) -> float:
        return float(self.seg_prefix[-1])


def _step_cost(problem: Problem, qa: np.ndarray, qb: np.ndarray, pa: np.ndarray,
               pb: np.ndarray) -> np.ndarray:
    """Cost of the motions ``qa -> qb`` ``(M, n)`` (radians) in the problem's metric, from the
    joint positions ``pa``, ``pb`` ``(M, n + 1, 2)`` already at hand (``(M,)``)."""
    metric = problem.cost_metric
    if metric is Metric.CSPACE:
        d = joint_delta(problem.arm, qa, qb)
        return np.sqrt((d * d).sum(axis=-1))
    if metric is Metric.EE:
        diff = pa[..., -1, :] - pb[..., -1, :]
        return np.sqrt((diff * diff).sum(axis=-1))
    return joints_distance_from_positions(pa, pb)


def _seen(problem: Problem, q: np.ndarray) -> np.ndarray:
    """Seen matrix ``(N, P)`` (``(N, 0)`` without inspection points)."""
    if problem.n_points == 0:
        return np.zeros((len(q), 0), dtype=bool)
    return problem.visibility.seen(q)


@dataclass
class _Candidates:
    """A batch of candidate edits.

    Edit ``c`` replaces segments ``a[c]..b[c]`` (waypoints ``a+1..b`` go) by the waypoint run
    ``new[start[c]:start[c + 1]]`` between ``q[a]`` and ``q[b + 1]``.
    """

    a: np.ndarray
    b: np.ndarray
    new: np.ndarray
    start: np.ndarray
    #: What each new waypoint sees ``(len(new), P)``; filled by :func:`_evaluate`.
    seen: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.a)

    def owner(self) -> np.ndarray:
        return np.repeat(np.arange(len(self)), np.diff(self.start))


def _point_at(w: _WorkPath, seg: np.ndarray, t: np.ndarray) -> np.ndarray:
    return interpolate(w.problem.arm, w.q[seg], w.q[seg + 1], t)


def _full_candidates(w: _WorkPath, a: np.ndarray, ta: np.ndarray, b: np.ndarray,
                     tb: np.ndarray) -> _Candidates:
    """Direct motions from ``(a, ta)`` to ``(b, tb)``: new waypoints ``A`` (if ``ta > 0``), ``B``
    (if ``tb < 1``)."""
    A, B = _point_at(w, a, ta), _point_at(w, b, tb)
    keep_a, keep_b = ta > 0.0, tb < 1.0
    rows = np.stack((A, B), axis=1)                       # (M, 2, n)
    mask = np.stack((keep_a, keep_b), axis=1)             # (M, 2)
    counts = mask.sum(axis=1)
    new = rows[mask]
    start = np.concatenate(([0], np.cumsum(counts)))
    return _Candidates(a=a, b=b, new=new, start=start)


def _partial_candidates(w: _WorkPath, a: np.ndarray, ta: np.ndarray, b: np.ndarray,
                        tb: np.ndarray, joints: np.ndarray) -> _Candidates:
    """Joint-subset shortcuts: joints ``joints[c]`` (mask ``(M, n)``) move straight from ``A``
    to ``B`` across the waypoints between, timed by the path parameter; the others keep their
    old values."""
    arm = w.problem.arm
    A, B = _point_at(w, a, ta), _point_at(w, b, tb)
    runs = []
    for c in range(len(a)):
        inner = w.q[a[c] + 1 : b[c] + 1]                 # old waypoints a+1..b
        # timed by the path parameter (segment index + fraction), as the other joints move
        s = (np.arange(a[c] + 1, b[c] + 1) - (a[c] + ta[c])) / ((b[c] + tb[c]) - (a[c] + ta[c]))
        straight = interpolate(arm, A[c], B[c], s)
        moved = np.where(joints[c], straight, inner)
        run = [A[c][None]] if ta[c] > 0.0 else []
        run.append(normalise(arm, moved))
        if tb[c] < 1.0:
            run.append(B[c][None])
        runs.append(np.concatenate(run))
    counts = np.array([len(r) for r in runs], dtype=int)
    new = np.concatenate(runs) if runs else np.zeros((0, arm.n_joints))
    return _Candidates(a=a, b=b, new=new, start=np.concatenate(([0], np.cumsum(counts))))


def _pose(arm: Arm, q: np.ndarray) -> np.ndarray:
    """End-effector poses ``(M, 3)``: position and unwrapped heading (radians)."""
    return np.concatenate((arm.end_effector(q), (arm.base_angle + q.sum(axis=-1))[:, None]), axis=1)


def _null_steps(arm: Arm, q: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """``direction`` ``(M, n)`` projected on the null space of the pose Jacobian at ``q``."""
    jac = arm.pose_jacobian(arm.joint_positions(q))
    pinv = np.linalg.pinv(jac)                                        # (M, n, 3)
    return direction - np.einsum("mij,mj->mi", pinv, np.einsum("mij,mj->mi", jac, direction))


def _pull_candidates(w: _WorkPath, rng: np.random.Generator, m: int) -> _Candidates | None:
    """``m`` pull edits (see the module docstring): interior waypoints drawn by their detour."""
    arm = w.problem.arm
    prev, here, nxt = w.q[:-2], w.q[1:-1], w.q[2:]
    to_a, to_b = joint_delta(arm, here, prev), joint_delta(arm, here, nxt)
    direct = _step_cost(w.problem, prev, nxt, w.pos[:-2], w.pos[2:])   # the problem's metric, as w.seg
    detour = np.maximum(w.seg[:-1] + w.seg[1:] - direct, 0.0)
    if detour.sum() <= MIN_GAIN:
        return None
    k = rng.choice(len(detour), size=m, p=detour / detour.sum())
    da, db = to_a[k], to_b[k]
    u = db - da
    t = np.clip(-(da * u).sum(axis=1) / np.maximum((u * u).sum(axis=1), MIN_GAIN), 0.0, 1.0)
    straight = da + t[:, None] * u                                    # to the projection
    frac = 2.0 ** -rng.uniform(0.0, PULL_OCTAVES, size=m)
    step = frac[:, None] * straight
    null = rng.random(m) < PULL_NULL_SHARE
    if null.any():
        c = here[k[null]]
        down = da[null] / np.maximum(np.linalg.norm(da[null], axis=1), MIN_GAIN)[:, None] + \
            db[null] / np.maximum(np.linalg.norm(db[null], axis=1), MIN_GAIN)[:, None]
        move = _null_steps(arm, c, down)
        scale = np.linalg.norm(straight[null], axis=1) / np.maximum(np.linalg.norm(move, axis=1), MIN_GAIN)
        q1 = c + (frac[null] * scale)[:, None] * move
        err = _pose(arm, c) - _pose(arm, q1)
        q1 = q1 + np.einsum("mij,mj->mi", np.linalg.pinv(arm.pose_jacobian(arm.joint_positions(q1))), err)
        step[null] = q1 - c
    new = normalise(arm, here[k] + step)
    return _Candidates(a=k, b=k + 1, new=new, start=np.arange(m + 1))


def _chains(w: _WorkPath, cand: _Candidates) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every candidate's motions as index pairs into ``concat(w.q, cand.new)``.

    Candidate ``c`` runs ``q[a], new[start[c]:start[c + 1]], q[b + 1]``. Returns the source and
    target indices of all its motions and the candidate owning each motion.
    """
    length = np.diff(cand.start) + 2
    chain_start = np.concatenate(([0], np.cumsum(length)[:-1]))
    owner = np.repeat(np.arange(len(cand)), length)
    local = np.arange(len(owner)) - chain_start[owner]
    idx = np.where(local == 0, cand.a[owner],
                   np.where(local == length[owner] - 1, cand.b[owner] + 1,
                            w.n + cand.start[owner] + local - 1))
    step = np.nonzero(local < length[owner] - 1)[0]
    return idx[step], idx[step + 1], owner[step]


def _evaluate(w: _WorkPath, cand: _Candidates) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Gain (workspace units), coverage-ok and motion-valid flags of every candidate, and the
    number of motions checked.

    Motions are checked (in one call) only for candidates that gain and keep coverage.
    """
    problem = w.problem
    m = len(cand)
    src, dst, who = _chains(w, cand)
    all_q = np.concatenate((w.q, cand.new))
    all_pos = np.concatenate((w.pos, problem.arm.joint_positions(cand.new))) if len(cand.new) else w.pos
    step_cost = _step_cost(problem, all_q[src], all_q[dst], all_pos[src], all_pos[dst])
    cost = np.bincount(who, weights=step_cost, minlength=m)
    gain = (w.seg_prefix[cand.b + 1] - w.seg_prefix[cand.a]) - cost
    ok = gain > MIN_GAIN
    cand.seen = _seen(problem, cand.new)
    if w.seen.shape[1]:
        # coverage: the counts without waypoints a+1..b, plus what the new waypoints see
        removed = w.prefix[cand.b + 1] - w.prefix[cand.a + 1]
        added = np.zeros((m, w.seen.shape[1]), dtype=int)
        np.add.at(added, cand.owner(), cand.seen.astype(int))
        needed = w.count > 0
        ok &= ((w.count - removed + added) > 0)[:, needed].all(axis=1)
    valid = ok.copy()
    live = ok[who]
    if live.any():
        # cheap screen first: a colliding sample state condemns its motion for sure
        a_q, b_q = all_q[src[live]], all_q[dst[live]]
        screened = _screen(problem, a_q, b_q)
        np.logical_and.at(valid, who[live], screened)
        live[live] = screened & valid[who[live]]
    n_checked = int(live.sum())
    if n_checked:
        motion_ok = problem.motion.motions_valid(all_q[src[live]], all_q[dst[live]])
        np.logical_and.at(valid, who[live], motion_ok)
    return gain, ok, valid, n_checked


def _screen(problem: Problem, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether the motions ``a -> b`` pass a coarse test: :data:`SCREEN_STATES` evenly spaced
    interior states, checked for validity only (no clearance). ``False`` is final (a state of
    the motion collides); ``True`` still needs the certified check."""
    t = np.arange(1, SCREEN_STATES + 1) / (SCREEN_STATES + 1)
    states = interpolate(problem.arm, a[:, None, :], b[:, None, :], t[None, :])
    ok = problem.validity.is_valid(states.reshape(-1, a.shape[1]))
    return ok.reshape(len(a), SCREEN_STATES).all(axis=1)


def _apply(w: _WorkPath, cand: _Candidates, chosen: list[int]) -> _WorkPath:
    """Apply non-overlapping candidates ``chosen`` (right to left) and rebuild the working path."""
    q = w.q
    seen = w.seen
    new_seen = cand.seen
    for c in sorted(chosen, key=lambda c: -cand.a[c]):
        a, b = cand.a[c], cand.b[c]
        s, e = cand.start[c], cand.start[c + 1]
        q = np.concatenate((q[: a + 1], cand.new[s:e], q[b + 1 :]))
        seen = np.concatenate((seen[: a + 1], new_seen[s:e], seen[b + 1 :]))
    return _WorkPath(w.problem, q, seen)


def _select(w: _WorkPath, cand: _Candidates, gain: np.ndarray, good: np.ndarray) -> list[int]:
    """Greedy by gain: candidates whose segment ranges are disjoint and that, together, still
    keep every seen point."""
    chosen: list[int] = []
    taken = np.zeros(max(w.n - 1, 0), dtype=bool)
    count = w.count.copy()
    needed = count > 0
    for c in np.argsort(-gain):
        if not good[c]:
            continue
        a, b = cand.a[c], cand.b[c]
        if taken[a : b + 1].any():
            continue
        if needed.any():
            after = (count - (w.prefix[b + 1] - w.prefix[a + 1])
                     + cand.seen[cand.start[c]:cand.start[c + 1]].sum(axis=0))
            if not (after[needed] > 0).all():
                continue
            count = after
        taken[a : b + 1] = True
        chosen.append(int(c))
    return chosen


# ---------------------------------------------------------------------- passes
def _remove_duplicates(w: _WorkPath) -> _WorkPath:
    """Drop waypoints equal to their predecessor (they see what it sees)."""
    if w.n < 3:
        return w
    dup = np.zeros(w.n, dtype=bool)
    dup[1:-1] = np.abs(joint_delta(w.problem.arm, w.q[:-2], w.q[1:-1])).max(axis=1) == 0.0
    if not dup.any():
        return w
    return _WorkPath(w.problem, w.q[~dup], w.seen[~dup])


def _greedy_pass(w: _WorkPath, deadline: Deadline) -> tuple[_WorkPath, int, int, bool]:
    """From each waypoint, jump to the farthest later waypoint one valid motion reaches; no step
    starts once ``deadline`` has expired. Returns the path, the edits, the motions checked and
    whether the deadline cut the pass short."""
    accepted = checked = 0
    i = 0
    while i < w.n - 2 and not deadline.expired():
        offsets = list(_GREEDY_FIRST_OFFSETS)
        while offsets[-1] * 2 < w.n:
            offsets.append(offsets[-1] * 2)
        targets = sorted({i + k for k in offsets if i + k < w.n} | {w.n - 1})
        targets = np.array([j for j in targets if j >= i + 2], dtype=int)
        if not len(targets):
            break
        a = np.full(len(targets), i)
        cand = _full_candidates(w, a, np.zeros(len(targets)), targets - 1, np.ones(len(targets)))
        _, ok, valid, n = _evaluate(w, cand)
        checked += n
        good = np.nonzero(ok & valid)[0]
        if len(good):
            w = _apply(w, cand, [int(good[-1])])      # the farthest target
            accepted += 1
        i += 1
    return w, accepted, checked, i < w.n - 2 and deadline.expired()


def _random_positions(w: _WorkPath, rng: np.random.Generator, m: int,
                      vertex_share: float) -> tuple[np.ndarray, ...]:
    """``m`` random pairs of path positions ``(a, ta) < (b, tb)`` on different segments, drawn
    uniformly along the path's cost; a share snaps to waypoints."""
    total = w.cost
    u = np.sort(rng.random((m, 2)) * total, axis=1)
    seg = np.clip(np.searchsorted(w.seg_prefix, u, side="right") - 1, 0, w.n - 2)
    frac = np.divide(u - w.seg_prefix[seg], w.seg[seg], out=np.zeros_like(u), where=w.seg[seg] > 0)
    frac = np.clip(frac, 0.0, 1.0)
    snap = rng.random(m) < vertex_share
    frac[snap, 0] = 0.0
    frac[snap, 1] = 1.0
    a, ta, b, tb = seg[:, 0], frac[:, 0], seg[:, 1], frac[:, 1]
    # a position at the very end of a segment is the next waypoint
    ta = np.where(ta >= 1.0, 0.0, ta)
    a = np.where(frac[:, 0] >= 1.0, a + 1, a)
    keep = b > a
    return a[keep], ta[keep], b[keep], tb[keep]


def _random_round(w: _WorkPath, rng: np.random.Generator, options: ShortcutOptions) -> tuple[_WorkPath, int, int]:
    n_joints = w.problem.arm.n_joints
    m_pull = round(options.batch * options.pull_share) if w.n >= 3 else 0
    m_partial = round((options.batch - m_pull) * options.partial_share) if n_joints > 1 else 0
    m_full = options.batch - m_pull - m_partial
    accepted = checked = 0
    batches = []
    if m_pull:
        pulls = _pull_candidates(w, rng, m_pull)
        if pulls is not None:
            batches.append(pulls)
    a, ta, b, tb = _random_positions(w, rng, m_full, options.vertex_share)
    if len(a):
        batches.append(_full_candidates(w, a, ta, b, tb))
    if m_partial:
        a, ta, b, tb = _random_positions(w, rng, m_partial, 0.0)
        if len(a):
            mask = rng.random((len(a), n_joints)) < 0.5
            # a proper, non-empty subset: force one joint in and one out
            mask[np.arange(len(a)), rng.integers(n_joints, size=len(a))] = True
            out = rng.integers(n_joints, size=len(a))
            mask[np.arange(len(a)), out] = False
            mask[np.arange(len(a)), (out + 1 + rng.integers(n_joints - 1, size=len(a))) % n_joints] = True
            batches.append(_partial_candidates(w, a, ta, b, tb, mask))
    if not batches:
        return w, 0, 0
    cand = _concat(batches)
    gain, ok, valid, checked = _evaluate(w, cand)
    chosen = _select(w, cand, gain, ok & valid)
    if chosen:
        w = _apply(w, cand, chosen)
        accepted = len(chosen)
    return w, accepted, checked


def _concat(batches: list[_Candidates]) -> _Candidates:
    offsets = np.cumsum([0] + [len(c.new) for c in batches[:-1]])
    return _Candidates(
        a=np.concatenate([c.a for c in batches]),
        b=np.concatenate([c.b for c in batches]),
        new=np.concatenate([c.new for c in batches]),
        start=np.concatenate([c.start[:-1] + off for c, off in zip(batches, offsets)]
                             + [[offsets[-1] + batches[-1].start[-1]]]),
    )


# ---------------------------------------------------------------------- entry point
def shortcut_path(problem: Problem, path: np.ndarray, options: ShortcutOptions | None = None,
                  rng: np.random.Generator | None = None,
                  deadline: Deadline | None = None) -> tuple[np.ndarray, ShortcutStats]:
    """Shorten a valid path by coverage-preserving shortcuts.

    Parameters
    ----------
    problem
        Supplies the arm, the certified motion checker, the inspection points and the cost
        metric.
    path
        Waypoints ``(N, n)`` (radians) of a valid path.
    options
        Budgets and the mix of edits.
    rng
        Source of every random choice.
    deadline
        The caller's deadline; the passes stop at it or at ``options.max_time_s``, whichever comes
        first, and return the path so far (every edit applied is complete and checked).

    Returns
    -------
    path
        The new waypoints; same first and last waypoint, never longer (the problem's metric),
        every point seen by some waypoint of the input is seen by some waypoint of the output.
    stats
        Rounds, accepted edits, motions checked and whether the time ran out.
    """
    options = options or ShortcutOptions()
    rng = rng if rng is not None else np.random.default_rng()
    deadline = resolve(deadline, options.max_time_s)
    w = _remove_duplicates(_WorkPath(problem, np.array(path, dtype=float)))
    if w.n < 3:
        return w.q, ShortcutStats(0, 0, 0)
    run = _Passes(w, rng, options, deadline)
    run.run()
    log.debug("shortcut: %d rounds, %d edits, %d motions checked, cost %.1f", run.rounds, run.accepted,
              run.checked, run.w.cost)
    return run.w.q, ShortcutStats(rounds=run.rounds, accepted=run.accepted, motions_checked=run.checked,
                                  budget_hit=run.cut_short)


class _Passes:
    """The passes of one :func:`shortcut_path` run: greedy, random rounds, greedy again."""

    def __init__(self, w: _WorkPath, rng: np.random.Generator, options: ShortcutOptions,
                 deadline: Deadline) -> None:
        self.w, self.rng, self.options, self.deadline = w, rng, options, deadline
        self.rounds = self.accepted = self.checked = 0
        #: Whether the deadline stopped a pass that had work left.
        self.cut_short = False

    def run(self) -> None:
        """Greedy pass, random rounds until the budget, the patience or the deadline, greedy pass."""
        if self.options.greedy:
            self.greedy()
        self.random_rounds()
        if self.options.greedy and self.w.n >= 3:
            self.greedy()

    def greedy(self) -> None:
        """One greedy pass (stops at the deadline)."""
        self.w, acc, chk, cut = _greedy_pass(self.w, self.deadline)
        self.accepted, self.checked = self.accepted + acc, self.checked + chk
        self.cut_short = self.cut_short or cut

    def random_rounds(self) -> None:
        """Random rounds up to ``max_rounds``, until ``patience`` rounds in a row gain too little
        or the deadline expires."""
        o, stall = self.options, 0
        while self.rounds < o.max_rounds and self.w.n >= 3:
            if self.deadline.expired():
                self.cut_short = True
                return
            before = self.w.cost
            self.w, acc, chk = _random_round(self.w, self.rng, o)
            self.rounds += 1
            self.accepted, self.checked = self.accepted + acc, self.checked + chk
            stall = stall + 1 if before - self.w.cost <= o.min_improvement * before else 0
            if stall >= o.patience:
                return
