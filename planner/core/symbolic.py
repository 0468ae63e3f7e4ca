"""CasADi building blocks for optimisation over arm configurations (viewpoint IK, smoothing).

Every function here builds *symbolic* expressions and works with either CasADi symbol type
(``SX``, or ``MX`` to be expanded); none of them solves anything. Conventions:

* A 2-D point is a pair ``(x, y)`` of scalar expressions or floats, so constant geometry
  (obstacle vertices) and symbolic geometry (joint positions) mix freely. Lengths are in the
  unit of the arm and world given: workspace units, or e.g. the arm's reach after
  :func:`scaled_geometry` (which NLPs should use: it keeps every quantity of order one).
* Clearance constraints are written as expressions ``g`` that must satisfy ``g >= 0``; their
  values are lengths (signed distances to a separating line), so they share one scale with
  the geometry.
* Angles are radians. Wrapping is smooth (``atan2`` of ``sin``/``cos``), never a modulo.

The clearance model is the *separating line*: two convex sets are disjoint iff some line
separates them. For a set of points ``A`` (a link: its two end points; a link at two waypoints:
four points, i.e. their convex hull) and a convex polygon or second point set ``B``, two auxiliary
variables, an angle ``phi`` and an offset ``b``, define the line ``n . x = b`` with
``n = (cos phi, sin phi)``; the constraints ``n . a - b >= margin_a`` for every ``a`` in ``A`` and
``b - n . v >= margin_b`` for every ``v`` in ``B`` say the convex hulls are at least
``margin_a + margin_b`` apart. Non-convex obstacles are first split into convex pieces
(:func:`convex_pieces`). Each block also yields an *initialisation* expression of its auxiliary
variables from the primary ones (a separating axis chosen among the candidate normals, as in the
separating-axis theorem), so a solver can be warm-started from any configuration by one
function call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from planner.core.arm import Arm
from planner.core.world import World

#: A symbolic (or constant) scalar.
Expr = ca.SX | ca.MX | float
#: A 2-D point as a pair of scalars (workspace units).
Point2 = tuple[Expr, Expr]

#: Regulariser of the norms of symbolic candidate axes (squared workspace units), keeping them
#: differentiable for degenerate (zero-length) segments.
AXIS_EPS = 1e-12
#: Relative area tolerance under which a polygon counts as convex (its hull is no bigger).
CONVEX_AREA_TOL = 1e-9


# ---------------------------------------------------------------------- solver plumbing
class ParamLayout:
    """Named parameters of an NLP: declare symbols by name and shape, pack values by name.

    The parameter vector is the column-major concatenation of the declared symbols, in the
    order they were declared, so the NLP is built once and each solve passes
    ``layout.pack(name=value, ...)`` instead of positions.

    Parameters
    ----------
    sym
        The CasADi symbol type, ``ca.SX`` or ``ca.MX``.
    """

    def __init__(self, sym: type = ca.SX) -> None:
        self._sym = sym
        self._shapes: dict[str, tuple[int, int]] = {}
        self._symbols: list[Any] = []

    def add(self, name: str, rows: int = 1, cols: int = 1) -> Any:
        """Declare parameter ``name`` of shape ``(rows, cols)`` and return its symbol."""
        if name in self._shapes:
            raise ValueError(f"parameter {name!r} declared twice")
        symbol = self._sym.sym(name, rows, cols)
        self._shapes[name] = (rows, cols)
        self._symbols.append(symbol)
        return symbol

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in vector order."""
        return tuple(self._shapes)

    @property
    def size(self) -> int:
        """Length of the parameter vector."""
        return sum(r * c for r, c in self._shapes.values())

    def vector(self) -> Any:
        """The symbolic parameter vector (the NLP's ``p``)."""
        return ca.vertcat(*(ca.vec(s) for s in self._symbols)) if self._symbols else self._sym(0, 1)

    def pack(self, **values: Any) -> np.ndarray:
        """The numeric parameter vector; every declared name must be given, with its shape."""
        missing = [n for n in self._shapes if n not in values]
        unknown = [n for n in values if n not in self._shapes]
        if missing or unknown:
            raise ValueError(f"parameters: missing {missing}, unknown {unknown}")
        parts = []
        for name, (rows, cols) in self._shapes.items():
            value = np.asarray(values[name], dtype=float)
            if value.size != rows * cols:
                raise ValueError(f"parameter {name!r}: expected {rows}x{cols} values, got shape {value.shape}")
            parts.append(value.reshape(rows, cols).ravel(order="F"))
        return np.concatenate(parts) if parts else np.zeros(0)

    def unpack(self, p: np.ndarray) -> dict[str, np.ndarray]:
        """Inverse of :meth:`pack`: name -> array of the declared shape."""
        p = np.asarray(p, dtype=float).ravel()
        if p.size != self.size:
            raise ValueError(f"expected {self.size} parameter values, got {p.size}")
        out, at = {}, 0
        for name, (rows, cols) in self._shapes.items():
            out[name] = p[at:at + rows * cols].reshape(rows, cols, order="F")
            at += rows * cols
        return out


def ipopt_options(*, max_iter: int, max_wall_time_s: float, tol: float, acceptable_tol: float,
                  expand: bool = False, extra: Sequence[tuple[str, Any]] = (),
                  **ipopt: Any) -> dict[str, Any]:
    """``nlpsol`` options for a silent IPOPT (no banner, no timing print).

    Parameters
    ----------
    max_iter, max_wall_time_s, tol, acceptable_tol
        IPOPT's ``max_iter``, ``max_wall_time`` (seconds), ``tol`` and ``acceptable_tol``.
    expand
        CasADi's ``expand`` (MX graphs evaluated as SX).
    extra
        Further IPOPT options as ``(name, value)`` pairs, applied last (user overrides).
    **ipopt
        Further IPOPT options by name (without the ``ipopt.`` prefix).
    """
    opts: dict[str, Any] = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                            "ipopt.max_iter": max_iter, "ipopt.max_wall_time": max_wall_time_s,
                            "ipopt.tol": tol, "ipopt.acceptable_tol": acceptable_tol}
    if expand:
        opts["expand"] = True
    for key, value in (*ipopt.items(), *extra):
        opts[f"ipopt.{key}"] = value
    return opts


# ---------------------------------------------------------------------- kinematics
def forward_kinematics(arm: Arm, q: ca.SX | ca.MX) -> tuple[list[Point2], Expr]:
    """Symbolic joint positions and end-effector heading of ``arm``.

    Parameters
    ----------
    arm
        The robot.
    q
        Joint angles, a column of ``n`` scalars (radians, relative to the previous link).

    Returns
    -------
    points
        ``n + 1`` points (workspace units): the base, every joint, the end effector last.
    heading
        End-effector (camera) heading, *unwrapped*: ``base_angle + sum(q)`` (radians).
    """
    x, y = arm.base
    theta: Expr = arm.base_angle
    points: list[Point2] = [(x, y)]
    for i, length in enumerate(arm.links):
        theta = theta + q[i]
        x = x + length * ca.cos(theta)
        y = y + length * ca.sin(theta)
        points.append((x, y))
    return points, theta


def smooth_wrap(a: Expr) -> Expr:
    """``a`` wrapped to ``(-pi, pi]`` as ``atan2(sin a, cos a)`` (radians; smooth except at ``pi``)."""
    return ca.atan2(ca.sin(a), ca.cos(a))


def bearing_offset(heading: Expr, origin: Point2, target: Point2) -> Expr:
    """Angle from the direction ``heading`` to the direction ``origin -> target`` (radians).

    Computed as ``atan2(h x d, h . d)`` with ``h = (cos heading, sin heading)`` and
    ``d = target - origin``: already wrapped to ``(-pi, pi]``, smooth wherever ``d != 0`` and the
    offset is not ``pi``. Keep ``origin`` away from ``target`` (see :func:`standoff`).
    """
    hx, hy = ca.cos(heading), ca.sin(heading)
    dx, dy = target[0] - origin[0], target[1] - origin[1]
    return ca.atan2(hx * dy - hy * dx, hx * dx + hy * dy)


def visibility_cost(arm: Arm, points: Sequence[Point2], heading: Expr, target: Point2) -> Expr:
    """The viewing cost ``J = (d / range)^2 + (2 * offset / fov)^2`` (dimensionless).

    ``d`` is the distance end effector -> target (workspace units) and ``offset`` the bearing
    offset of the target from the camera heading (radians). ``J <= 1`` implies the target is in
    range and inside the field of view (not that it is unoccluded). Without a range limit
    (``arm.range is None``) only the angle term remains.
    """
    ee = points[-1]
    angle_term = (2.0 * bearing_offset(heading, ee, target) / arm.fov) ** 2
    if arm.range is None:
        return angle_term
    dx, dy = target[0] - ee[0], target[1] - ee[1]
    return (dx * dx + dy * dy) / (arm.range * arm.range) + angle_term


def standoff(points: Sequence[Point2], target: Point2, distance: Expr) -> Expr:
    """``|ee - target|^2 - distance^2`` (workspace units squared); ``>= 0`` keeps the camera off the
    target, where the bearing offset is undefined."""
    ee = points[-1]
    dx, dy = target[0] - ee[0], target[1] - ee[1]
    return dx * dx + dy * dy - distance * distance


def joint_closeness(arm: Arm, q: ca.SX | ca.MX, q_ref: ca.SX | ca.MX) -> Expr:
    """Smooth squared distance between configurations (radians squared).

    Free joints use ``2 (1 - cos(q - q_ref)) = (2 sin(dq / 2))^2``, which equals ``dq^2`` to
    fourth order, is periodic (no wrap needed) and smooth everywhere; limited joints, which never
    wrap, use ``dq^2``.
    """
    limited = arm.limited
    total: Expr = 0.0
    for i in range(arm.n_joints):
        d = q[i] - q_ref[i]
        total = total + (d * d if limited[i] else 2.0 * (1.0 - ca.cos(d)))
    return total


# ---------------------------------------------------------------------- convex pieces
@dataclass(frozen=True, eq=False)
class ConvexPiece:
    """A convex part of an obstacle.

    Attributes
    ----------
    vertices
        ``(k, 2)`` counter-clockwise vertices without repetition or collinear ones (workspace
        units).
    owner
        Index of the obstacle (in ``World.obstacles``) this piece belongs to.
    """

    vertices: np.ndarray
    owner: int

    @property
    def outward_normals(self) -> np.ndarray:
        """Unit outward normals ``(k, 2)`` of the edges ``v[i] -> v[i + 1]``."""
        e = np.roll(self.vertices, -1, axis=0) - self.vertices
        n = np.stack((e[:, 1], -e[:, 0]), axis=1)
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Euclidean distance from points ``(..., 2)`` to the piece (0 inside; workspace units)."""
        p = np.asarray(points, dtype=float)
        a = self.vertices
        inside = ((p[..., None, :] - a) * self.outward_normals).sum(axis=-1).max(axis=-1) <= 0.0
        b = np.roll(a, -1, axis=0)
        d = b - a
        w = p[..., None, :] - a
        t = np.clip((w * d).sum(axis=-1) / (d * d).sum(axis=-1), 0.0, 1.0)
        e = w - t[..., None] * d
        dist = np.sqrt((e * e).sum(axis=-1).min(axis=-1))
        return np.where(inside, 0.0, dist)


def _clean_ring(poly: Polygon) -> np.ndarray:
    ring = orient(poly.simplify(0.0), 1.0)
    return np.asarray(ring.exterior.coords, dtype=float)[:-1]


def _is_convex(poly: Polygon) -> bool:
    return poly.convex_hull.area <= poly.area * (1.0 + CONVEX_AREA_TOL)


def convex_pieces(world: World, merge: bool = True) -> tuple[ConvexPiece, ...]:
    """Split every obstacle of ``world`` into convex pieces whose union is the obstacle.

    Convex obstacles stay whole. Others are triangulated with shapely's constrained Delaunay
    triangulation and, with ``merge``, neighbouring pieces are merged greedily while their union
    stays convex (largest merged area first; Hertel-Mehlhorn style: at most four times the
    minimum number of pieces). Fewer pieces mean fewer separating lines in an NLP.
    """
    pieces: list[ConvexPiece] = []
    for owner, ring in enumerate(world.obstacles):
        poly = Polygon(ring)
        if _is_convex(poly):
            pieces.append(ConvexPiece(_clean_ring(poly), owner))
            continue
        parts = list(shapely.constrained_delaunay_triangles(poly).geoms)
        while merge:
            best: tuple[float, int, int, Polygon] | None = None
            for i in range(len(parts)):
                for j in range(i + 1, len(parts)):
                    shared = parts[i].intersection(parts[j])
                    if shared.length <= 0.0:
                        continue
                    union = parts[i].union(parts[j])
                    if (union.geom_type == "Polygon" and _is_convex(union)
                            and (best is None or union.area > best[0])):
                        best = (union.area, i, j, union)
            if best is None:
                break
            _, i, j, union = best
            parts = [p for k, p in enumerate(parts) if k not in (i, j)] + [union]
        pieces.extend(ConvexPiece(_clean_ring(p), owner) for p in parts)
    return tuple(pieces)


# ---------------------------------------------------------------------- separating lines
def _is_symbolic(v: Any) -> bool:
    return isinstance(v, (ca.SX, ca.MX))


def _point_matrix(points: Sequence[Point2] | np.ndarray) -> Any:
    """Points as an ``(m, 2)`` matrix: numpy when all are constant, else a CasADi matrix."""
    if isinstance(points, np.ndarray):
        return np.asarray(points, dtype=float).reshape(-1, 2)
    if not any(_is_symbolic(c) for p in points for c in p):
        return np.array([[float(p[0]), float(p[1])] for p in points])
    return ca.vertcat(*[ca.horzcat(p[0], p[1]) for p in points])


def _axis_candidates(points: Any) -> list[Any]:
    """Both unit normals of every segment between consecutive points (closed chain for > 2)."""
    m = points.shape[0]
    pairs = [(i, i + 1) for i in range(m - 1)] + ([(m - 1, 0)] if m > 2 else [])
    out = []
    for i, j in pairs:
        e = points[j, :] - points[i, :]
        if isinstance(points, np.ndarray):
            norm = float(np.hypot(e[0], e[1]))
            if norm > 0.0:
                out += [np.array([e[1], -e[0]]) / norm, np.array([-e[1], e[0]]) / norm]
            continue
        norm = ca.sqrt(e[0] ** 2 + e[1] ** 2 + AXIS_EPS)
        out += [ca.vertcat(e[1], -e[0]) / norm, ca.vertcat(-e[1], e[0]) / norm]
    return out


def _project(points: Any, axis: Any) -> Any:
    """``points @ axis``: numpy when both are constant."""
    if isinstance(points, np.ndarray) and isinstance(axis, np.ndarray):
        return points @ axis
    return ca.mtimes(ca.DM(points) if isinstance(points, np.ndarray) else points, axis)


def _centroid(points: Any) -> Any:
    """Centroid of an ``(m, 2)`` point matrix as a ``(2, 1)`` column."""
    if isinstance(points, np.ndarray):
        return ca.DM(points.mean(axis=0))
    return ca.transpose(ca.sum1(points)) / points.shape[0]


def separating_line(
    a_points: Sequence[Point2] | np.ndarray,
    b_points: Sequence[Point2] | np.ndarray,
    phi: Expr,
    offset: Expr,
    margin_a: Expr | Sequence[Expr],
    margin_b: Expr = 0.0,
    b_axes: np.ndarray | None = None,
) -> tuple[Any, Expr, Expr]:
    """Constraints that the line ``(phi, offset)`` separates two point sets, and an initial guess.

    Parameters
    ----------
    a_points
        Points of set A (e.g. a link's two end points), symbolic or constant.
    b_points
        Points of set B: a convex polygon's vertices ``(k, 2)`` or symbolic points.
    phi, offset
        The auxiliary variables: angle of the line normal, pointing from B to A (radians), and
        offset (workspace units): the line is ``n . x = offset``, ``n = (cos phi, sin phi)``.
    margin_a
        Required distance of each A point from the line (workspace units); one value or one per
        point.
    margin_b
        Required distance of every B point from the line (workspace units).
    b_axes
        Candidate separating directions from B for the initial guess, ``(c, 2)``; for a constant
        convex polygon its outward edge normals. ``None`` derives them from B's points.

    Returns
    -------
    g
        Column of expressions that must be ``>= 0``: one per A point, then one per B point.
    phi0, offset0
        Initial guess of ``phi`` and ``offset`` as expressions of the A and B points: among the
        candidate directions (edge normals of both sets, and the direction between their
        centroids) the one with the largest gap, the offset centred in that gap with the margins
        balanced. For disjoint convex sets the chosen line separates them (separating-axis
        theorem).
    """
    A = _point_matrix(a_points)
    B = _point_matrix(b_points)
    m = A.shape[0]
    margins = ca.vertcat(*margin_a) if isinstance(margin_a, (list, tuple)) else margin_a * ca.DM.ones(m)
    g = _separation_rows(A, B, phi, offset, margins, margin_b)
    phi0, offset0 = _widest_gap_line(A, B, margins, margin_b, b_axes)
    return g, phi0, offset0


def _separation_rows(A: Any, B: Any, phi: Expr, offset: Expr, margins: Any, margin_b: Expr) -> Any:
    """``n . a - offset - margin_a >= 0`` for every row ``a`` of ``A``, then
    ``offset - n . v - margin_b >= 0`` for every row ``v`` of ``B``, ``n = (cos phi, sin phi)``
    (lengths in the points' unit)."""
    n = ca.vertcat(ca.cos(phi), ca.sin(phi))
    return ca.vertcat(_project(A, n) - offset - margins, offset - _project(B, n) - margin_b)


def _widest_gap_line(A: Any, B: Any, margins: Any, margin_b: Expr,
                     b_axes: np.ndarray | None) -> tuple[Expr, Expr]:
    """The initial guess of :func:`separating_line`: among the candidate axes (the direction
    between the centroids, then the edge normals of A, then ``b_axes`` or those of B) the first
    with the widest gap between the margin-shifted projections; returns its angle (radians) and
    the offset centred in the gap (the points' unit).

    All candidates are projected at once (one row per quantity, one column per axis), so a build
    makes a few CasADi calls per line rather than a few per axis; the values are the same."""
    d = _centroid(A) - _centroid(B)
    candidates = [d / ca.sqrt(ca.sumsqr(d) + AXIS_EPS), *_axis_candidates(A)]
    candidates += list(b_axes) if b_axes is not None else _axis_candidates(B)
    axes = ca.horzcat(*candidates)
    lo = _b_extremes(B, candidates) + margin_b
    hi = _row_extreme(_project(A, axes) - ca.repmat(margins, 1, len(candidates)), largest=False)
    _, cx, cy, twice_mid = _first_widest([hi - lo, axes[0, :], axes[1, :], lo + hi])
    return ca.atan2(cy, cx), 0.5 * twice_mid


def _b_extremes(B: Any, candidates: list[Any]) -> Any:
    """Row of ``max(B @ c)`` per candidate axis ``c``: plain numbers where both are constant."""
    if not isinstance(B, np.ndarray):
        return _row_extreme(_project(B, ca.horzcat(*candidates)), largest=True)
    constant = [isinstance(c, np.ndarray) for c in candidates]
    symbolic = [c for c, k in zip(candidates, constant) if not k]
    sym_iter = iter([] if not symbolic else ca.horzsplit(
        _row_extreme(_project(B, ca.horzcat(*symbolic)), largest=True)))
    return ca.horzcat(*[float((B @ c).max()) if k else next(sym_iter) for c, k in zip(candidates, constant)])


def _row_extreme(values: Any, largest: bool) -> Any:
    """Per column of a ``(m, c)`` matrix its largest (or smallest) entry, a ``(1, c)`` row."""
    pick = ca.fmax if largest else ca.fmin
    out = values[0, :]
    for i in range(1, values.shape[0]):
        out = pick(out, values[i, :])
    return out


def _first_widest(rows: list[Any]) -> list[Any]:
    """The column of ``rows`` (rows of equal length: the gap first) whose gap is the largest, the
    first such on ties: a pairwise knockout, the left one kept unless the right one is wider."""
    while rows[0].shape[1] > 1:
        n = rows[0].shape[1]
        pairs = 2 * (n // 2)
        wider = rows[0][:, 1:pairs:2] > rows[0][:, 0:pairs:2]
        kept = [ca.if_else(wider, r[:, 1:pairs:2], r[:, 0:pairs:2]) for r in rows]
        rows = [ca.horzcat(k, r[:, n - 1]) for k, r in zip(kept, rows)] if n % 2 else kept
    return rows


# ---------------------------------------------------------------------- problem assembly
class NLPBuilder:
    """Collects decision variables, parameters, constraints and initial-guess expressions.

    Decision variables come in two kinds: *primary* ones (joint angles) whose initial values the
    caller supplies, and *auxiliary* ones (separating lines) whose initial values are
    expressions of the primary variables and the parameters (see :meth:`init_function`).

    Parameters
    ----------
    sym
        ``casadi.SX`` (default) or ``casadi.MX``.
    """

    def __init__(self, sym: type = ca.SX) -> None:
        self.sym = sym
        self._x: list = []
        self._lbx: list[np.ndarray] = []
        self._ubx: list[np.ndarray] = []
        self._init: list = []
        self._primary: list = []
        self._p: list = []
        self._g: list = []
        self._lbg: list[float] = []
        self._ubg: list[float] = []
        self.labels: list[str] = []

    # variables and parameters
    def primary(self, name: str, n: int, lb: np.ndarray | float = -math.inf,
                ub: np.ndarray | float = math.inf) -> ca.SX | ca.MX:
        """A vector of ``n`` primary variables with bounds; returns the symbol."""
        v = self.sym.sym(name, n)
        self._add_var(v, lb, ub, v)
        self._primary.append(v)
        return v

    def auxiliary(self, name: str, n: int) -> ca.SX | ca.MX:
        """``n`` unbounded auxiliary variables; give their initial guess with :meth:`initialise`."""
        v = self.sym.sym(name, n)
        self._add_var(v, -math.inf, math.inf, None)
        return v

    def initialise(self, var: ca.SX | ca.MX, init: Sequence[Expr]) -> None:
        """Set the initial-guess expressions of the auxiliary variables ``var``."""
        for k, v in enumerate(self._x):
            if v is var:
                if len(init) != v.shape[0]:
                    raise ValueError(f"{v.shape[0]} initial values needed, got {len(init)}")
                self._init[k] = ca.vertcat(*init)
                return
        raise ValueError("not a variable of this builder")

    def parameter(self, name: str, n: int) -> ca.SX | ca.MX:
        """A vector of ``n`` parameters (fixed per solve)."""
        v = self.sym.sym(name, n)
        self._p.append(v)
        return v

    def _add_var(self, v, lb, ub, init) -> None:
        n = v.shape[0]
        self._x.append(v)
        self._lbx.append(np.broadcast_to(np.asarray(lb, dtype=float), (n,)).copy())
        self._ubx.append(np.broadcast_to(np.asarray(ub, dtype=float), (n,)).copy())
        self._init.append(init)

    # constraints
    def constrain(self, exprs: Sequence[Expr] | ca.SX | ca.MX, lb: float = 0.0,
                  ub: float = math.inf, label: str = "") -> slice:
        """Add ``lb <= e <= ub`` for every expression (a list or a column); returns the rows'
        slice in ``g``."""
        start = len(self._lbg)
        col = exprs if isinstance(exprs, (ca.SX, ca.MX)) else (
            ca.vertcat(*exprs) if len(exprs) else None)
        rows = 0 if col is None else col.shape[0]
        if rows:
            self._g.append(col)
            self._lbg += [lb] * rows
            self._ubg += [ub] * rows
            self.labels += [label] * rows
        return slice(start, start + rows)

    # results
    @property
    def x(self) -> ca.SX | ca.MX:
        """All decision variables, stacked."""
        return ca.vertcat(*self._x)

    @property
    def p(self) -> ca.SX | ca.MX:
        """All parameters, stacked."""
        return ca.vertcat(*self._p)

    @property
    def g(self) -> ca.SX | ca.MX:
        """All constraint expressions, stacked."""
        return ca.vertcat(*self._g)

    @property
    def lbx(self) -> np.ndarray:
        return np.concatenate(self._lbx)

    @property
    def ubx(self) -> np.ndarray:
        return np.concatenate(self._ubx)

    @property
    def lbg(self) -> np.ndarray:
        return np.asarray(self._lbg, dtype=float)

    @property
    def ubg(self) -> np.ndarray:
        return np.asarray(self._ubg, dtype=float)

    def nlp(self, objective: Expr) -> dict:
        """The ``{"x", "p", "f", "g"}`` dictionary for :func:`casadi.nlpsol`."""
        return {"x": self.x, "p": self.p, "f": objective, "g": self.g}

    def init_function(self, name: str = "init") -> ca.Function:
        """``(primary values..., parameters) -> full x0``: the auxiliary initial guesses evaluated."""
        missing = [str(v) for v, i in zip(self._x, self._init) if i is None]
        if missing:
            raise ValueError(f"no initial guess for {', '.join(missing)}")
        return ca.Function(name, [*self._primary, self.p], [ca.vertcat(*self._init)])


# ---------------------------------------------------------------------- constraint families
def bounds_constraints(builder: NLPBuilder, world: World, points: Sequence[Point2],
                       clearance: float, centre: tuple[float, float] | None = None,
                       radii: Sequence[float] | None = None) -> None:
    """Keep the symbolic points at least ``clearance`` (workspace units) inside the world bounds.

    Constant points (the base) are skipped. With ``centre`` and ``radii`` — point ``i`` never
    gets further than ``radii[i]`` from ``centre`` (for an arm: the base and the cumulative link
    lengths) — rows that can never be active are left out.
    """
    xmin, ymin, xmax, ymax = world.bounds
    for i, (x, y) in enumerate(points):
        if not isinstance(x, (ca.SX, ca.MX)):
            continue
        if centre is None or radii is None:
            lo_x = lo_y = -math.inf
            hi_x = hi_y = math.inf
        else:
            lo_x, hi_x = centre[0] - radii[i], centre[0] + radii[i]
            lo_y, hi_y = centre[1] - radii[i], centre[1] + radii[i]
        rows = []
        if lo_x < xmin + clearance:
            rows.append(x - xmin - clearance)
        if hi_x > xmax - clearance:
            rows.append(xmax - clearance - x)
        if lo_y < ymin + clearance:
            rows.append(y - ymin - clearance)
        if hi_y > ymax - clearance:
            rows.append(ymax - clearance - y)
        builder.constrain(rows, label=f"point {i} in bounds")


def clear_of_pieces(builder: NLPBuilder, name: str, a_points: Sequence[Point2],
                    pieces: Sequence[ConvexPiece], margin_a: Expr | Sequence[Expr]) -> list[slice]:
    """A separating line between the point set ``a_points`` and each convex piece.

    Adds two auxiliary variables per piece (angle, offset) and ``len(a_points) + k`` rows per
    piece of ``k`` vertices. ``margin_a`` (workspace units, one or one per point) is the
    required distance of the points from the piece. Returns the rows of each piece in ``g``
    (a solver may relax rows that cannot be active by setting their lower bound to ``-inf``).
    """
    rows = []
    for k, piece in enumerate(pieces):
        aux = builder.auxiliary(f"{name}_piece{k}", 2)
        g, phi0, off0 = separating_line(a_points, piece.vertices, aux[0], aux[1], margin_a, 0.0,
                                        b_axes=piece.outward_normals)
        builder.initialise(aux, [phi0, off0])
        rows.append(builder.constrain(g, label=f"{name} vs piece {k}"))
    return rows


def clear_of_each_other(builder: NLPBuilder, name: str, a_points: Sequence[Point2],
                        b_points: Sequence[Point2], clearance: Expr) -> None:
    """A separating line between two symbolic point sets (e.g. two non-adjacent links), each
    kept ``clearance / 2`` (workspace units) from it."""
    aux = builder.auxiliary(name, 2)
    g, phi0, off0 = separating_line(a_points, b_points, aux[0], aux[1], 0.5 * clearance,
                                    0.5 * clearance)
    builder.initialise(aux, [phi0, off0])
    builder.constrain(g, label=name)


def link_pairs(n_links: int) -> list[tuple[int, int]]:
    """Pairs of non-adjacent links ``(i, j)``, ``j >= i + 2``."""
    return [(i, j) for i in range(n_links) for j in range(i + 2, n_links)]


def scaled_geometry(arm: Arm, world: World, scale: float) -> tuple[Arm, World]:
    """The arm and the world with every length divided by ``scale`` (angles unchanged).

    Posing an NLP in units of, e.g., the arm's reach keeps positions, offsets and clearances
    of order one, which IPOPT's tolerances and barrier handle better than raw workspace units.
    """
    if not scale > 0.0:
        raise ValueError(f"scale must be positive, got {scale}")
    s = 1.0 / scale
    arm_s = Arm(links=tuple(v * s for v in arm.links), base=(arm.base[0] * s, arm.base[1] * s),
                base_angle=arm.base_angle, fov=arm.fov,
                range=None if arm.range is None else arm.range * s,
                joint_limits=arm.joint_limits, self_occlusion=arm.self_occlusion)
    world_s = World(bounds=tuple(v * s for v in world.bounds),
                    obstacles=tuple(r * s for r in world.obstacles))
    return arm_s, world_s
