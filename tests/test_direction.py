"""Rule 4 of the supervisor: on which side a cluster is passed (mca_gym.controllers.direction)."""

import numpy as np

from mca_gym.controllers.direction import extent_side, shortest_side
from mca_gym.controllers.limit_cycle import CLOCKWISE, COUNTER_CLOCKWISE, avoidance_direction


def test_both_rules_agree_with_adouanes_sign_for_one_isolated_obstacle():
    rng = np.random.default_rng(0)
    for _ in range(100):
        offset = rng.uniform(-0.8, 0.8)
        if abs(offset) < 0.05:
            continue
        obstacle = (5.0, offset, 0.5)
        r_c = 1.0
        expected = avoidance_direction((0.0, 0.0), obstacle[:2], (10.0, 0.0))
        assert extent_side((0.0, 0.0), (10.0, 0.0), [obstacle], [r_c]) == expected
        side = shortest_side((0.0, 0.0), (10.0, 0.0), 0, [obstacle], [(r_c, 2.0)], np.empty((0, 2)), 0.2)
        assert side == expected


def test_shortest_side_sees_a_wall_the_local_rule_cannot():
    # the obstacle lies below the goal line, so the local rule passes above it; a wall of unexplained
    # returns from the obstacle's safety disc upward (the part within the query's 4 m) closes that side
    robot, goal, obstacle, r_c = (3.0, 0.0), (10.0, 0.0), (5.0, -0.3, 1.0), 1.5
    wall = np.array([(5.0, y) for y in np.arange(1.0, 20.0, 0.1)])
    local = extent_side(robot, goal, [obstacle], [r_c])
    sensed = shortest_side(robot, goal, 0, [obstacle], [(r_c, 3.0)], wall, 0.3)
    assert shortest_side(robot, goal, 0, [obstacle], [(r_c, 3.0)], np.empty((0, 2)), 0.3) == local
    assert {local, sensed} == {CLOCKWISE, COUNTER_CLOCKWISE}
    # below the obstacle (passing it on the robot's right): the orbit turns counter-clockwise
    assert sensed == COUNTER_CLOCKWISE and local == CLOCKWISE


def test_extent_side_passes_a_cluster_where_it_extends_less():
    # three discs reaching far above the goal line, one barely below it: pass below
    members = [(5.0, 0.2, 0.4), (5.0, 1.2, 0.4), (5.0, 2.2, 0.4)]
    side = extent_side((0.0, 0.0), (10.0, 0.0), members, [0.6, 0.6, 0.6])
    assert side == extent_side((0.0, 0.0), (10.0, 0.0), [(5.0, 0.1, 0.4)], [0.6]) == COUNTER_CLOCKWISE
