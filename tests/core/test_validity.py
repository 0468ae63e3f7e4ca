"""Configuration validity: known answers, and the fast code against the shapely reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from random_worlds import arms, configs, validity_ambiguous, worlds
from shapely.geometry import LineString, MultiLineString

from planner.core import reference
from planner.core.arm import Arm
from planner.core.validity import CHUNK, ArmValidity
from planner.core.world import World

BOX_AT_TIP = np.array([[150.0, 50.0], [200.0, 50.0], [200.0, 100.0], [150.0, 100.0]])


def one_link(*obstacles: np.ndarray, base: tuple[float, float] = (50.0, 50.0),
             bounds: tuple[float, float, float, float] = (0.0, 0.0, 300.0, 300.0)) -> ArmValidity:
    """A 100-unit single link at ``base`` in a 300 x 300 world with ``obstacles``."""
    return ArmValidity(Arm(links=(100.0,), base=base), World(bounds, obstacles))


def random_configs(n: int, count: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-math.pi, math.pi, size=(count, n))


# ---------------------------------------------------------------------- known answers
def test_link_touching_an_obstacle_corner_is_invalid() -> None:
    v = one_link(BOX_AT_TIP)  # the tip (150, 50) is the box's corner: obstacles are closed
    assert not v.is_valid(np.zeros(1))
    assert v.first_problem([0.0]) == "link 0 touches obstacle 0"
    assert not reference.is_valid(v.arm, v.world, [0.0])


@pytest.mark.parametrize(
    ("base", "angle"),
    [((40.0, 120.0), 0.0), ((200.0, 120.0), math.pi), ((120.0, 40.0), math.pi / 2),
     ((120.0, 200.0), -math.pi / 2)],
    ids=["from the left", "from the right", "from below", "from above"],
)
def test_link_tip_touching_each_side_of_an_obstacle_is_invalid(base, angle) -> None:
    # a 60-unit link whose tip lands exactly on the middle of one side of [100, 140]^2
    square = np.array([[100.0, 100.0], [140.0, 100.0], [140.0, 140.0], [100.0, 140.0]])
    v = ArmValidity(Arm(links=(60.0,), base=base), World((0.0, 0.0, 300.0, 300.0), (square,)))
    assert not v.is_valid(np.array([angle]))
    assert v.first_problem([angle]) == "link 0 touches obstacle 0"
    short = ArmValidity(Arm(links=(60.0 - 1e-9,), base=base), v.world)
    assert short.is_valid(np.array([angle]))
    valid, clear = short.check(np.array([[angle]]))
    assert valid[0] and 0.0 < clear[0] < 1e-8


def test_link_just_short_of_an_obstacle_is_valid() -> None:
    v = one_link(BOX_AT_TIP + np.array([1e-6, 0.0]))
    assert v.is_valid(np.zeros(1))
    assert v.first_problem([0.0]) is None


def test_link_crossing_a_thin_obstacle_without_an_endpoint_inside_is_invalid() -> None:
    sliver = np.array([[99.9, 0.0], [100.1, 0.0], [100.1, 299.0], [99.9, 299.0]])
    v = one_link(sliver)
    assert not v.is_valid(np.zeros(1))
    assert v.first_problem([0.0]) == "link 0 touches obstacle 0"


def test_link_collinear_with_an_edge() -> None:
    # edge on the line y = 50, overlapping the link's x range, then separated from it
    overlapping = np.array([[120.0, 50.0], [250.0, 50.0], [250.0, 80.0]])
    apart = np.array([[160.0, 50.0], [250.0, 50.0], [250.0, 80.0]])
    assert not one_link(overlapping).is_valid(np.zeros(1))
    assert one_link(apart).is_valid(np.zeros(1))
    assert one_link(apart).first_problem([0.0]) is None


def test_bounds_are_inclusive() -> None:
    v = one_link(base=(0.0, 0.0), bounds=(0.0, 0.0, 100.0, 100.0))
    assert v.is_valid(np.zeros(1))  # lies on the border, tip on the corner (100, 0)
    assert not v.is_valid(np.array([-0.01]))
    assert v.first_problem([-0.01]).startswith("joint 1 at (")
    assert "out of bounds" in v.first_problem([-0.01])


def test_base_inside_an_obstacle_makes_every_config_invalid() -> None:
    v = one_link(np.array([[40.0, 40.0], [60.0, 40.0], [60.0, 60.0], [40.0, 60.0]]))
    assert not v.is_valid(random_configs(1, 20, seed=1)).any()
    assert v.first_problem([1.0]) == "the base lies in an obstacle"


def test_adjacent_links_folding_onto_each_other_are_invalid() -> None:
    v = ArmValidity(Arm(links=(50.0, 50.0), base=(150.0, 150.0)), World((0.0, 0.0, 300.0, 300.0)))
    folded = np.array([[0.0, math.pi], [0.3, -math.pi], [0.0, 3.0 * math.pi]])
    assert not v.is_valid(folded).any()
    assert v.first_problem([0.0, math.pi]) == "links 0 and 1 fold onto each other"
    almost = np.array([[0.0, math.pi - 1e-6], [0.0, -math.pi + 1e-6]])
    assert v.is_valid(almost).all()


def test_non_adjacent_links_crossing_are_invalid() -> None:
    v = ArmValidity(Arm(links=(10.0, 10.0, 10.0), base=(50.0, 50.0)), World((0.0, 0.0, 100.0, 100.0)))
    # link 2 comes back down across link 0 (hand-drawn: it crosses y = 50 near x = 53.8)
    assert not v.is_valid(np.array([0.0, 2.5, 2.5]))
    assert v.first_problem([0.0, 2.5, 2.5]) == "links 0 and 2 collide"
    assert v.is_valid(np.array([0.0, 2.0, 2.0]))  # curls up but stays above link 0


def test_joint_limits() -> None:
    arm = Arm(links=(50.0, 50.0), base=(150.0, 150.0), joint_limits=((0.0, 1.0), None))
    v = ArmValidity(arm, World((0.0, 0.0, 300.0, 300.0)))
    assert v.is_valid(np.array([[0.0, 3.0], [1.0, -3.0], [0.5, 0.0]])).all()
    assert not v.is_valid(np.array([[-0.01, 0.0], [1.01, 0.0], [1.0 + 2 * math.pi, 0.0]])).any()
    assert v.first_problem([1.5, 0.0]).startswith("joint 0 angle 1.5 is outside its limits")


def test_scalar_and_batch_shapes() -> None:
    v = one_link()
    assert v.is_valid(np.zeros(1)) is True
    assert v.is_valid(np.zeros((3, 1))).shape == (3,)
    valid, clear = v.check(np.zeros((3, 1)))
    assert valid.shape == clear.shape == (3,)


def test_clearance_known_value() -> None:
    # link from (50, 50) to (150, 50); box 10 units right of the tip; border 50 below the tip
    box = np.array([[160.0, 40.0], [200.0, 40.0], [200.0, 60.0], [160.0, 60.0]])
    valid, clear = one_link(box).check(np.array([[0.0]]))
    assert valid[0]
    assert clear[0] == pytest.approx(10.0)
    # pointing left: the tip (-50, 50) is out of bounds
    valid, clear = one_link(box).check(np.array([[math.pi]]))
    assert not valid[0] and clear[0] == 0.0


def test_clearance_counts_half_the_distance_between_non_adjacent_links() -> None:
    # links 0 and 2 parallel, 4 units apart: clearance 2 (each may move 2 before they meet)
    arm = Arm(links=(10.0, 4.0, 10.0), base=(50.0, 50.0))
    v = ArmValidity(arm, World((0.0, 0.0, 100.0, 100.0)))
    valid, clear = v.check(np.array([[0.0, math.pi / 2, math.pi / 2]]))
    assert valid[0]
    assert clear[0] == pytest.approx(2.0)


def test_batches_larger_than_a_chunk(cluttered_motion) -> None:
    v = cluttered_motion.validity
    q = random_configs(4, 2 * CHUNK + 17, seed=3)
    batch = v.is_valid(q)
    assert batch.any() and not batch.all()
    assert batch.tolist() == [v.is_valid_one(row) for row in q.tolist()]
    assert v.check(q)[0].tolist() == batch.tolist()


# ---------------------------------------------------------------------- against the reference
def assert_agrees(v: ArmValidity, q: np.ndarray) -> tuple[int, int]:
    """Check the fast predicates against the reference on ``q``; return (compared, valid)."""
    rows = q.tolist()
    keep = [i for i, row in enumerate(rows) if not validity_ambiguous(v.arm, v.world, row)]
    if not keep:
        return 0, 0
    batch = v.is_valid(q)
    checked, clear = v.check(q)
    for i in keep:
        row = rows[i]
        truth = reference.is_valid(v.arm, v.world, row)
        assert batch[i] == truth, (row, v.first_problem(row))
        assert checked[i] == truth
        assert v.is_valid_one(row) == truth
        assert (v.first_problem(row) is None) == truth
        if truth:
            assert clear[i] == pytest.approx(true_clearance(v, row), rel=1e-9, abs=1e-9)
        else:
            assert clear[i] == 0.0
    return len(keep), int(batch[keep].sum())


def true_clearance(v: ArmValidity, q: list[float]) -> float:
    """Clearance of a valid configuration, from shapely distances (see ``ArmValidity.check``)."""
    joints = v.arm.joint_positions_one(q)
    segs = reference.links(v.arm, q)
    xmin, ymin, xmax, ymax = v.world.bounds
    out = min(min(x - xmin, xmax - x, y - ymin, ymax - y) for x, y in joints[1:])
    if v.world.obstacles:
        arm_lines = MultiLineString([list(s.coords) for s in segs])
        out = min(out, min(arm_lines.distance(p) for p in reference.polygons(v.world)))
    for i in range(len(segs)):
        for j in range(i + 2, len(segs)):
            out = min(out, 0.5 * LineString(segs[i]).distance(segs[j]))
    return out


@pytest.mark.parametrize("name", ["room_motion", "cluttered_motion", "snake_inspection"])
def test_bundled_problems_agree_with_reference(name: str, request: pytest.FixtureRequest) -> None:
    problem = request.getfixturevalue(name)
    q = random_configs(problem.arm.n_joints, 250, seed=11)
    compared, n_valid = assert_agrees(problem.validity, q)
    assert compared >= 0.99 * len(q)  # near-degenerate configurations are rare
    assert 0 < n_valid < compared  # both outcomes occur, so the comparison has teeth


@pytest.mark.slow
@given(data=st.data())
def test_fast_validity_agrees_with_shapely_reference(data: st.DataObject) -> None:
    world = data.draw(worlds())
    arm = data.draw(arms(world))
    q_drawn = np.array(data.draw(configs(arm.n_joints)))
    seed = data.draw(st.integers(0, 2**32 - 1))
    q = np.concatenate([q_drawn, random_configs(arm.n_joints, 16, seed)])
    assert_agrees(ArmValidity(arm, world), q)


def test_random_worlds_exercise_both_outcomes() -> None:
    """The hypothesis worlds are not trivially all-valid or all-invalid."""
    valid_total = invalid_total = 0

    @settings(max_examples=60)  # 30 left the valid count near the bound (48-70) depending on run order
    @given(data=st.data())
    def probe(data: st.DataObject) -> None:
        nonlocal valid_total, invalid_total
        world = data.draw(worlds())
        arm = data.draw(arms(world))
        res = ArmValidity(arm, world).is_valid(random_configs(arm.n_joints, 24, 0))
        valid_total += int(res.sum())
        invalid_total += int((~res).sum())

    probe()
    assert valid_total > 50 and invalid_total > 50


def test_link_pair_kernels_give_the_geometry_modules_numbers() -> None:
    """The validity checker's 1-D kernels decide and measure link pairs exactly as
    :mod:`planner.core.geometry` does (bit for bit), on random segments, touching ones included."""
    from planner.core import validity
    from planner.core.geometry import segment_segment_dist, segments_intersect

    rng = np.random.default_rng(7)
    p1, p2, q1, q2 = (rng.integers(0, 6, size=(20000, 2)).astype(float) for _ in range(4))  # many collinear
    coords = (p1[:, 0], p1[:, 1], p2[:, 0], p2[:, 1], q1[:, 0], q1[:, 1], q2[:, 0], q2[:, 1])
    meet = segments_intersect(p1, p2, q1, q2)
    np.testing.assert_array_equal(validity._hits(*coords), meet)
    apart = np.sqrt(validity._apart_segments_d2(*coords))
    assert meet.any() and (~meet).any()
    np.testing.assert_array_equal(apart[~meet], segment_segment_dist(p1, p2, q1, q2)[~meet])
