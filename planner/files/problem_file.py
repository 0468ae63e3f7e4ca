"""Problem files: reading (native and course JSON) and writing them.

Two formats are read, told apart by their keys (see the README for both):

* the native JSON format (``world``, ``robot``, ``start``, ``goal``, ``inspection``);
* the course JSON format (``WIDTH``, ``HEIGHT``, ``OBSTACLES``, ``START`` or
  ``INSPECTOR_START``, ``GOAL``, ``INSPECTION_POINTS``), loaded unchanged with the course arm
  and bounds ``[0, WIDTH - 1] x [0, HEIGHT - 1]``.

Every problem in a file is checked on load; a bad one raises :class:`InputError` naming the
file and the field.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Polygon, box

from planner.core.arm import COURSE_FOV, COURSE_LINKS, COURSE_RANGE, Arm
from planner.core.metrics import Metric
from planner.core.motion_check import MotionOptions
from planner.core.problem import DEFAULT_GOAL_TOLERANCE, Goal, Inspection, Problem
from planner.core.validity import ArmValidity
from planner.core.world import World, open_ring
from planner.files.errors import InputError
from planner.files.json_input import MAX_ANGLE_RAD, decode_text, parse_json, read_input_bytes


# ---------------------------------------------------------------------- field readers
class _Reader:
    """Typed access to JSON fields that raises :class:`InputError` naming the field."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, name: str, message: str) -> InputError:
        return InputError(self.source, name, message)

    def number(self, value: Any, name: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(name, f"expected a number, got {_kind(value)}")
        try:
            out = float(value)
        except OverflowError:
            raise self.fail(name, "number too large (not a finite double)") from None
        if not math.isfinite(out):
            raise self.fail(name, f"must be finite, got {value}")
        return out

    def angle(self, value: Any, name: str) -> float:
        """A number that is an angle (radians): at most :data:`MAX_ANGLE_RAD` in magnitude."""
        out = self.number(value, name)
        if abs(out) > MAX_ANGLE_RAD:
            raise self.fail(name, f"angle {out:.6g} rad is out of range (at most {MAX_ANGLE_RAD:g} in magnitude)")
        return out

    def vector(self, value: Any, name: str, length: int | None = None) -> np.ndarray:
        if not isinstance(value, list):
            raise self.fail(name, f"expected a list of numbers, got {_kind(value)}")
        if length is not None and len(value) != length:
            raise self.fail(name, f"expected {length} numbers, got {len(value)}")
        return np.array([self.number(v, f"{name}[{i}]") for i, v in enumerate(value)])

    def points(self, value: Any, name: str) -> np.ndarray:
        if not isinstance(value, list):
            raise self.fail(name, f"expected a list of [x, y] points, got {_kind(value)}")
        out = np.array([self.vector(p, f"{name}[{i}]", 2) for i, p in enumerate(value)])
        return out.reshape(-1, 2)

    def mapping(self, value: Any, name: str, allowed: set[str]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(name, f"expected an object, got {_kind(value)}")
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise self.fail(f"{name}.{unknown[0]}" if name else unknown[0],
                            f"unknown field (expected one of {', '.join(sorted(allowed))})")
        return value


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    return {bool: "a boolean", str: "a string", list: "a list", dict: "an object"}.get(
        type(value), type(value).__name__
    )


# ---------------------------------------------------------------------- loading
def load_problem(path: str | Path) -> Problem:
    """Read a problem file in the native or the course format.

    Raises
    ------
    InputError
        The file is unreadable, too large, not UTF-8, not strict JSON (see
        :mod:`planner.files.json_input`), or any field is missing, mistyped or invalid.
    """
    path = Path(path)
    return problem_from_bytes(read_input_bytes(path), source=str(path), default_name=path.stem)


def problem_from_bytes(data: bytes, source: str = "<input>", default_name: str = "problem") -> Problem:
    """Build a problem from the bytes of a problem file (UTF-8 JSON, either format).

    Raises
    ------
    InputError
        As :func:`load_problem`.
    """
    return problem_from_dict(parse_json(source, decode_text(source, data)), source=source,
                             default_name=default_name)


def problem_from_dict(data: Any, source: str = "<input>", default_name: str = "problem") -> Problem:
    """Build a problem from parsed JSON (either format); see :func:`load_problem`."""
    r = _Reader(source)
    if not isinstance(data, dict):
        raise r.fail("", f"expected a JSON object at the top level, got {_kind(data)}")
    if "WIDTH" in data or "HEIGHT" in data or "OBSTACLES" in data:
        return _course_problem(r, data, default_name)
    return _native_problem(r, data, default_name)


_NATIVE_KEYS = {"name", "world", "robot", "start", "goal", "inspection", "motion", "cost"}


_COURSE_KEYS = {"WIDTH", "HEIGHT", "OBSTACLES", "START", "INSPECTOR_START", "GOAL", "INSPECTION_POINTS"}


def _course_problem(r: _Reader, data: dict[str, Any], name: str) -> Problem:
    data = r.mapping(data, "", _COURSE_KEYS)
    for key in ("WIDTH", "HEIGHT", "OBSTACLES"):
        if key not in data:
            raise r.fail(key, "missing")
    width, height = r.number(data["WIDTH"], "WIDTH"), r.number(data["HEIGHT"], "HEIGHT")
    if width <= 1 or height <= 1:
        raise r.fail("WIDTH" if width <= 1 else "HEIGHT", "must be greater than 1")
    bounds = (0.0, 0.0, width - 1.0, height - 1.0)
    world = _world(r, bounds, data["OBSTACLES"], "OBSTACLES")
    arm = Arm(links=COURSE_LINKS, fov=COURSE_FOV, range=COURSE_RANGE)
    start_key = "START" if "START" in data else "INSPECTOR_START"
    if start_key not in data:
        raise r.fail("START", "missing (START or INSPECTOR_START)")
    start = _config(r, data[start_key], start_key, arm)
    goal = None
    if "GOAL" in data:
        goal = _goal_from_config(r, arm, world, _config(r, data["GOAL"], "GOAL", arm), "GOAL",
                                 DEFAULT_GOAL_TOLERANCE)
    inspection = None
    if "INSPECTION_POINTS" in data:
        inspection = Inspection(points=r.points(data["INSPECTION_POINTS"], "INSPECTION_POINTS"))
    if goal is None and inspection is None:
        raise r.fail("GOAL", "missing (a course problem needs GOAL or INSPECTION_POINTS)")
    return _finish(r, name, arm, world, start, start_key, goal, inspection, "course", MotionOptions())


def _native_problem(r: _Reader, data: dict[str, Any], default_name: str) -> Problem:
    data = r.mapping(data, "", _NATIVE_KEYS)
    for key in ("world", "start"):
        if key not in data:
            raise r.fail(key, "missing")
    name = data.get("name", default_name)
    if not isinstance(name, str):
        raise r.fail("name", f"expected a string, got {_kind(name)}")
    wd = r.mapping(data["world"], "world", {"bounds", "width", "height", "obstacles"})
    if "bounds" in wd:
        b = r.vector(wd["bounds"], "world.bounds", 4)
        if not (b[0] < b[2] and b[1] < b[3]):
            raise r.fail("world.bounds", "expected [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax")
        bounds = tuple(float(v) for v in b)
    elif "width" in wd and "height" in wd:
        w, h = r.number(wd["width"], "world.width"), r.number(wd["height"], "world.height")
        if w <= 0 or h <= 0:
            raise r.fail("world.width" if w <= 0 else "world.height", "must be positive")
        bounds = (0.0, 0.0, w, h)
    else:
        raise r.fail("world.bounds", "missing (give bounds, or width and height)")
    world = _world(r, bounds, wd.get("obstacles", []), "world.obstacles")
    arm = _arm(r, data["robot"]) if "robot" in data else Arm()
    start = _config(r, data["start"], "start", arm)
    goal = None
    if data.get("goal") is not None:
        gd = r.mapping(data["goal"], "goal", {"config", "position", "tolerance"})
        tol = r.number(gd.get("tolerance", DEFAULT_GOAL_TOLERANCE), "goal.tolerance")
        if tol <= 0:
            raise r.fail("goal.tolerance", f"must be positive, got {tol}")
        if "config" in gd:
            goal = _goal_from_config(r, arm, world, _config(r, gd["config"], "goal.config", arm),
                                     "goal.config", tol)
        elif "position" in gd:
            pos = r.vector(gd["position"], "goal.position", 2)
            if not world.in_bounds(pos):
                raise r.fail("goal.position", f"({pos[0]:g}, {pos[1]:g}) lies outside the world bounds")
            goal = Goal(position=pos, tolerance=tol)
        else:
            raise r.fail("goal", "needs config or position")
    inspection = None
    if data.get("inspection") is not None:
        idata = r.mapping(data["inspection"], "inspection", {"points", "coverage"})
        if "points" not in idata:
            raise r.fail("inspection.points", "missing")
        pts = r.points(idata["points"], "inspection.points")
        if len(pts) == 0:
            raise r.fail("inspection.points", "empty")
        cov = _coverage(r, idata.get("coverage", 1.0), "inspection.coverage")
        inspection = Inspection(points=pts, coverage=cov)
    motion = MotionOptions()
    if "motion" in data:
        md = r.mapping(data["motion"], "motion", {"resolution"})
        if "resolution" in md:
            res = r.number(md["resolution"], "motion.resolution")
            if res <= 0:
                raise r.fail("motion.resolution", "must be positive")
            motion = MotionOptions(resolution=res)
    cost = data.get("cost", Metric.JOINTS.value)
    if not isinstance(cost, str) or cost not in {m.value for m in Metric}:
        raise r.fail("cost", f"expected one of {', '.join(m.value for m in Metric)}, got {cost!r}")
    problem = _finish(r, name, arm, world, start, "start", goal, inspection, "native", motion)
    return problem.with_cost(cost)


def _coverage(r: _Reader, value: Any, name: str) -> float:
    cov = r.number(value, name)
    if not 0.0 < cov <= 1.0:
        raise r.fail(name, f"must be in (0, 1], got {cov:g}")
    return cov


def _finish(r: _Reader, name: str, arm: Arm, world: World, start: np.ndarray, start_key: str,
            goal: Goal | None, inspection: Inspection | None, fmt: str,
            motion: MotionOptions) -> Problem:
    problem = Problem(name=name, arm=arm, world=world, start=start, goal=goal,
                      inspection=inspection, source=r.source, format=fmt, motion_options=motion)
    why = problem.validity.first_problem(start)
    if why is not None:
        raise r.fail(start_key, f"start configuration is invalid: {why}")
    return problem


def _world(r: _Reader, bounds: tuple[float, ...], obstacles: Any, name: str) -> World:
    if not isinstance(obstacles, list):
        raise r.fail(name, f"expected a list of polygons, got {_kind(obstacles)}")
    frame = box(*bounds)
    rings = []
    for i, ob in enumerate(obstacles):
        field_name = f"{name}[{i}]"
        ring = open_ring(r.points(ob, field_name))
        if len(ring) < 3:
            raise r.fail(field_name, f"a polygon needs at least 3 distinct vertices, got {len(ring)}")
        poly = Polygon(ring)
        if not poly.is_valid or poly.area <= 0.0:
            raise r.fail(field_name, "polygon is self-intersecting or degenerate")
        if not frame.covers(poly):
            raise r.fail(field_name, "polygon extends outside the world bounds")
        rings.append(ring)
    return World(bounds=bounds, obstacles=tuple(rings))


def _arm(r: _Reader, value: Any) -> Arm:
    d = r.mapping(value, "robot", {"links", "base", "base_angle", "fov", "range", "joint_limits",
                                   "self_occlusion"})
    if "links" not in d:
        raise r.fail("robot.links", "missing")
    links = r.vector(d["links"], "robot.links")
    if len(links) == 0:
        raise r.fail("robot.links", "needs at least one link")
    for i, v in enumerate(links):
        if v <= 0:
            raise r.fail(f"robot.links[{i}]", f"link length must be positive, got {v:g}")
    base = r.vector(d.get("base", [0.0, 0.0]), "robot.base", 2)
    base_angle = r.angle(d.get("base_angle", 0.0), "robot.base_angle")
    fov = r.number(d.get("fov", COURSE_FOV), "robot.fov")
    if not 0 < fov <= 2 * math.pi:
        raise r.fail("robot.fov", f"must be in (0, 2*pi] radians, got {fov:g}")
    rng = d.get("range")
    if rng is not None:
        rng = r.number(rng, "robot.range")
        if rng <= 0:
            raise r.fail("robot.range", f"must be positive (or null for unlimited), got {rng:g}")
    limits = None
    if d.get("joint_limits") is not None:
        lim = d["joint_limits"]
        if not isinstance(lim, list) or len(lim) != len(links):
            raise r.fail("robot.joint_limits", f"expected {len(links)} entries ([lo, hi] or null)")
        limits = []
        for i, entry in enumerate(lim):
            if entry is None:
                limits.append(None)
                continue
            lo, hi = r.vector(entry, f"robot.joint_limits[{i}]", 2)
            if not lo < hi:
                raise r.fail(f"robot.joint_limits[{i}]", f"needs lo < hi, got [{lo:g}, {hi:g}]")
            limits.append((float(lo), float(hi)))
        limits = tuple(limits)
    occl = d.get("self_occlusion", False)
    if not isinstance(occl, bool):
        raise r.fail("robot.self_occlusion", f"expected true or false, got {_kind(occl)}")
    return Arm(links=tuple(links), base=(base[0], base[1]), base_angle=base_angle, fov=fov,
               range=rng, joint_limits=limits, self_occlusion=occl)


def _config(r: _Reader, value: Any, name: str, arm: Arm) -> np.ndarray:
    if isinstance(value, list) and len(value) != arm.n_joints:
        raise r.fail(name, f"expected {arm.n_joints} joint angles (one per link), got {len(value)}")
    q = r.vector(value, name, arm.n_joints)
    for i, v in enumerate(q):
        r.angle(v, f"{name}[{i}]")
    return q


def _goal_from_config(r: _Reader, arm: Arm, world: World, q: np.ndarray, name: str,
                      tol: float) -> Goal:
    why = ArmValidity(arm, world).first_problem(q)
    if why is not None:
        raise r.fail(name, f"goal configuration is invalid: {why}")
    return Goal(position=arm.end_effector(q), tolerance=tol, config=q)


# ---------------------------------------------------------------------- writing
def problem_to_dict(problem: Problem) -> dict[str, Any]:
    """The native-format JSON object of a problem (round-trips through :func:`problem_from_dict`)."""
    arm, world = problem.arm, problem.world
    robot: dict[str, Any] = {
        "links": list(arm.links),
        "base": list(arm.base),
        "base_angle": arm.base_angle,
        "fov": arm.fov,
        "range": arm.range,
    }
    if arm.joint_limits is not None:
        robot["joint_limits"] = [None if v is None else list(v) for v in arm.joint_limits]
    if arm.self_occlusion:
        robot["self_occlusion"] = True
    out: dict[str, Any] = {
        "name": problem.name,
        "world": {"bounds": list(world.bounds), "obstacles": [r.tolist() for r in world.obstacles]},
        "robot": robot,
        "start": problem.start.tolist(),
    }
    if problem.goal is not None:
        g = problem.goal
        out["goal"] = ({"config": g.config.tolist()} if g.config is not None
                       else {"position": g.position.tolist()})
        out["goal"]["tolerance"] = g.tolerance
    if problem.inspection is not None:
        out["inspection"] = {"points": problem.inspection.points.tolist(),
                             "coverage": problem.inspection.coverage}
    if problem.motion_options != MotionOptions():
        out["motion"] = {"resolution": problem.motion_options.resolution}
    if problem.cost_metric is not Metric.JOINTS:
        out["cost"] = problem.cost_metric.value
    return out
