"""Certified motion validity: a straight joint-space motion is accepted only if it is free.

A motion from ``a`` to ``b`` moves every free joint along its shortest arc (limited joints
linearly), all joints interpolated linearly in time.

Guarantee
---------
If joint ``i`` turns by ``d_i`` over a step, no point of the arm moves by more than
``D = sum_i |d_i| * R_i`` (``R_i``: the length of the chain beyond joint ``i``). The motion is
sampled so that ``D <= resolution`` between consecutive states, and every state is checked
exactly. A step between two valid states with clearances ``c_k``, ``c_k+1`` (see
:meth:`planner.core.validity.ArmValidity.check`) is *certified* when ``c_k + c_k+1 > D``: at any time
inside the step each arm point is within ``s D`` of its first and ``(1 - s) D`` of its last
position, so it cannot reach an obstacle, the border or another link. Uncertified steps are
bisected (up to ``max_subdivisions`` times, then the motion is rejected). Adjacent links
folding onto each other (a relative joint passing through +-pi) is decided exactly from the
joint arcs. An accepted motion is therefore collision-free for *every* intermediate time,
not only at the sampled states, and obstacles of any thinness are caught.

A batch checks a coarse subset of every motion's states first (:data:`COARSE_STRIDE`) and the
rest only for the motions still valid: a blocked motion is usually rejected after a few states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.core.arm import wrap_angle
from planner.core.metrics import interpolate, joint_delta
from planner.core.validity import ArmValidity

#: Default sampling resolution (workspace units): the most any arm point moves between two
#: states checked before certification refines a step.
DEFAULT_RESOLUTION = 10.0
#: The states of a motion checked first: every ``COARSE_STRIDE``-th and the last; the others only
#: for the motions none of those rejected (a motion that folds has none checked). The decisions
#: are the same; 48 000 16-nearest roadmap edges of iris_like are checked 1.24x faster (2.93 s
#: against 3.65 s), those of the room and of cluttered_inspection 1.11x, 2000-3000 motions
#: between random valid configurations 3.3x.
COARSE_STRIDE = 8


@dataclass(frozen=True)
class MotionOptions:
    """Options of :class:`MotionChecker`.

    Attributes
    ----------
    resolution
        Initial sampling resolution: no point of the arm moves more than this many workspace
        units between consecutive checked states.
    max_subdivisions
        How often an uncertified step may be bisected before the motion is rejected.
    """

    resolution: float = DEFAULT_RESOLUTION
    max_subdivisions: int = 8

    def __post_init__(self) -> None:
        if not (self.resolution > 0.0 and math.isfinite(self.resolution)):
            raise ValueError(f"resolution must be a positive number of workspace units, got {self.resolution}")
        if self.max_subdivisions < 0:
            raise ValueError(f"max_subdivisions must be >= 0, got {self.max_subdivisions}")


class MotionChecker:
    """Batch motion validity for one arm and world.

    Parameters
    ----------
    validity
        The state checker.
    options
        Sampling and certification options.

    Attributes
    ----------
    states_checked
        States passed to the state checker so far (the work done: the states of a motion
        rejected in the first pass, or one that folds, are not all counted).
    """

    def __init__(self, validity: ArmValidity, options: MotionOptions | None = None) -> None:
        self.validity = validity
        self.arm = validity.arm
        self.options = options or MotionOptions()
        self._lever = self.arm.lever_arms
        self.states_checked = 0

    def displacement_bound(self, a: np.ndarray, b: np.ndarray, delta: np.ndarray | None = None) -> np.ndarray:
        """Upper bound on how far any arm point moves from ``a`` to ``b`` (workspace units);
        ``delta``: the joint motions ``joint_delta(arm, a, b)`` when already known."""
        return np.abs(joint_delta(self.arm, a, b) if delta is None else delta) @ self._lever

    def motion_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the motion from configuration ``a`` to ``b`` is collision-free."""
        return bool(self.motions_valid(np.asarray(a, float)[None], np.asarray(b, float)[None])[0])

    def path_valid(self, path: np.ndarray) -> bool:
        """Whether every waypoint and every motion of a path ``(N, n)`` is valid."""
        path = np.asarray(path, dtype=float)
        if len(path) == 1:
            return bool(self.validity.is_valid(path)[0])
        return bool(self.motions_valid(path[:-1], path[1:]).all())

    def motions_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Validity of many motions ``a[k] -> b[k]`` (``(M, n)`` each) in one batch: ``(M,)``."""
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        m_count = len(a)
        if m_count == 0:
            return np.zeros(0, dtype=bool)
        ok = ~self._folds(a, b)
        bound = self.displacement_bound(a, b)
        steps = np.maximum(1, np.ceil(bound / self.options.resolution).astype(int))
        # every state of every motion, numbered in one flat array
        owner = np.repeat(np.arange(m_count), steps + 1)
        first = np.concatenate(([0], np.cumsum(steps + 1)[:-1]))
        local = np.arange(len(owner)) - first[owner]
        t = local / steps[owner]
        coarse = (local % COARSE_STRIDE == 0) | (local == steps[owner])
        clear = self._check_states(a, b, ok, owner, t, coarse)
        self._certify_steps(a, b, ok, owner, t, clear, bound / steps, first + steps)
        return ok

    def _check_states(self, a: np.ndarray, b: np.ndarray, ok: np.ndarray, owner: np.ndarray, t: np.ndarray,
                      coarse: np.ndarray) -> np.ndarray:
        """Check the states of the motions still ``ok`` (``(M,)``, cleared in place for every motion
        with an invalid state): state ``s`` of motion ``owner[s]`` at time ``t[s]`` in ``[0, 1]``
        (dimensionless), the ``coarse`` ones ``(S,)`` first, the others only for the motions those
        did not reject. Returns the clearances ``(S,)`` (workspace units; 0 where a state is
        invalid or was not checked, which only happens for a rejected motion)."""
        clear = np.zeros(len(owner))
        for first_pass in (True, False):
            idx = np.flatnonzero((coarse == first_pass) & ok[owner])
            if not len(idx):
                continue
            valid, c = self.validity.check(interpolate(self.arm, a[owner[idx]], b[owner[idx]], t[idx]))
            clear[idx] = c
            self.states_checked += len(idx)
            ok[owner[idx[~valid]]] = False
        return clear

    def _certify_steps(self, a: np.ndarray, b: np.ndarray, ok: np.ndarray, owner: np.ndarray, t: np.ndarray,
                       clear: np.ndarray, step: np.ndarray, last: np.ndarray) -> None:
        """Certify the steps between consecutive states of the motions still ``ok`` (``(M,)``,
        cleared in place for every motion with a step left uncertified), bisecting the uncertified
        ones: ``owner``, ``t`` and ``clear`` (workspace units) per state as from
        :meth:`_check_states`, ``step[m]`` the most any arm point moves in one step of motion ``m``
        (workspace units), ``last[m]`` the index of its last state."""
        is_step = np.ones(len(owner), dtype=bool)
        is_step[last] = False
        k = np.nonzero(is_step)[0]
        s_owner = owner[k]
        s_t0, s_t1 = t[k], t[k + 1]
        s_c0, s_c1 = clear[k], clear[k + 1]
        s_d = step[s_owner]
        pending = ok[s_owner] & ~(s_c0 + s_c1 > s_d) & (s_d > 0.0)
        s_owner, s_t0, s_t1, s_c0, s_c1, s_d = (
            v[pending] for v in (s_owner, s_t0, s_t1, s_c0, s_c1, s_d)
        )
        for _ in range(self.options.max_subdivisions):
            live = ok[s_owner]
            if not live.any():
                break
            s_owner, s_t0, s_t1, s_c0, s_c1, s_d = (v[live] for v in (s_owner, s_t0, s_t1, s_c0, s_c1, s_d))
            tm = 0.5 * (s_t0 + s_t1)
            m_valid, m_clear = self.validity.check(interpolate(self.arm, a[s_owner], b[s_owner], tm))
            self.states_checked += len(tm)
            ok[s_owner[~m_valid]] = False
            half = 0.5 * s_d
            left_open = ~(s_c0 + m_clear > half)
            right_open = ~(m_clear + s_c1 > half)
            s_owner = np.concatenate((s_owner[left_open], s_owner[right_open]))
            s_t0 = np.concatenate((s_t0[left_open], tm[right_open]))
            s_t1 = np.concatenate((tm[left_open], s_t1[right_open]))
            s_c0 = np.concatenate((s_c0[left_open], m_clear[right_open]))
            s_c1 = np.concatenate((m_clear[left_open], s_c1[right_open]))
            s_d = np.concatenate((half[left_open], half[right_open]))
        # steps still uncertified after the last bisection reject their motion
        ok[s_owner[ok[s_owner]]] = False

    def _folds(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether a relative joint (1..n-1) passes through +-pi during the motion."""
        if a.shape[1] < 2:
            return np.zeros(len(a), dtype=bool)
        start = wrap_angle(a[:, 1:])
        end = start + joint_delta(self.arm, a, b)[:, 1:]
        return ((end >= math.pi) | (end <= -math.pi) | (start == -math.pi)).any(axis=1)
