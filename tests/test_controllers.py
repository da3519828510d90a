"""The controllers against their equations (limit_cycle_mca.md sections 2-4)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mca_gym.controllers.attraction import (
    AttractionConfig,
    PIDState,
    lyapunov_attraction_command,
    pid_attraction_command,
    point_velocity_command,
)
from mca_gym.controllers.limit_cycle import (
    CLOCKWISE,
    COUNTER_CLOCKWISE,
    LimitCycleConfig,
    avoidance_direction,
    desired_heading,
    field,
    field_jacobian,
    heading_rate,
    limit_cycle_command,
)
from mca_gym.robot import offset_jacobian, unicycle_step, wrap_angle

V_MAX, W_MAX, DT = 0.5, 2.0, 0.01


class TestAttraction:
    @settings(max_examples=40, deadline=None)
    @given(x=st.floats(-5, 5), y=st.floats(-5, 5), theta=st.floats(-math.pi, math.pi))
    def test_v1_strictly_decreases_along_closed_loop(self, x, y, theta):
        cfg = AttractionConfig()
        target = (0.0, 0.0)
        pose = (x, y, theta)
        if math.hypot(x, y) <= 0.2:
            return  # already inside the goal region: the env ends the episode there
        for _ in range(3000):
            v, w, V = lyapunov_attraction_command(pose, target, V_MAX, W_MAX, cfg)
            if V < 1e-4:
                break
            pose = unicycle_step(pose, v, w, DT)
            _, _, v_next = lyapunov_attraction_command(pose, target, V_MAX, W_MAX, cfg)
            assert v_next < V, f"V1 rose from {V} to {v_next}"
        assert V < 1e-2  # P_t converged near the target

    @given(
        theta=st.floats(-math.pi, math.pi), ux=st.floats(-0.3, 0.3), uy=st.floats(-0.3, 0.3), l2=st.floats(-0.2, 0.2)
    )
    def test_inverse_is_exact_when_unsaturated_for_any_l2(self, theta, ux, uy, l2):
        cfg = AttractionConfig(l1=0.3, l2=l2)
        v, w = point_velocity_command(theta, ux, uy, 10.0, 100.0, cfg)
        if v > 0:  # forward: P_t moves with exactly the requested velocity
            np.testing.assert_allclose(offset_jacobian(theta, 0.3, l2) @ [v, w], [ux, uy], atol=1e-9)

    @given(theta=st.floats(-math.pi, math.pi), ux=st.floats(-3, 3), uy=st.floats(-3, 3))
    def test_saturation_keeps_direction_and_limits(self, theta, ux, uy):
        cfg = AttractionConfig()
        v, w = point_velocity_command(theta, ux, uy, V_MAX, W_MAX, cfg)
        assert 0.0 <= v <= V_MAX + 1e-12 and abs(w) <= W_MAX + 1e-12
        p_dot = offset_jacobian(theta, cfg.l1) @ [v, w]
        e = -np.array([ux, uy])  # u = -K e: the error the command should reduce
        assert float(e @ p_dot) <= 1e-12  # V1_dot = e . P_t_dot <= 0, also when turning in place

    def test_turns_in_place_when_target_is_behind(self):
        v, w, _ = lyapunov_attraction_command((0.0, 0.0, 0.0), (-3.0, 0.5), V_MAX, W_MAX, AttractionConfig())
        assert v == 0.0 and w == W_MAX  # target behind-left: rotate counter-clockwise

    def test_pid_variant_reaches_the_goal_region(self):
        cfg, state, pose = AttractionConfig(), PIDState(), (0.0, 0.0, 1.0)
        steps = 0
        while math.dist(pose[:2], (3.0, 2.0)) > 0.2 and steps < 200:  # the env's goal radius
            v, w, V, state = pid_attraction_command(pose, (3.0, 2.0), state, 0.1, V_MAX, W_MAX, cfg)
            pose = unicycle_step(pose, v, w, 0.1)
            steps += 1
        assert math.dist(pose[:2], (3.0, 2.0)) <= 0.2


class TestLimitCycle:
    @pytest.mark.parametrize("s", [CLOCKWISE, COUNTER_CLOCKWISE])
    @pytest.mark.parametrize("r0", [0.2, 0.9, 1.5, 3.0])
    def test_orbit_radius_converges_from_inside_and_outside(self, s, r0):
        r_c, mu = 1.0, 2.0
        p = np.array([r0, 0.0])
        for _ in range(20000):
            p = p + 0.001 * np.array(field(p[0], p[1], r_c, mu, s))
        assert np.hypot(*p) == pytest.approx(r_c, abs=1e-3)

    def test_rotation_sense(self):
        # at the top of the circle clockwise moves +x, counter-clockwise -x
        assert field(0.0, 1.0, 1.0, 2.0, CLOCKWISE) == pytest.approx((1.0, 0.0))
        assert field(0.0, 1.0, 1.0, 2.0, COUNTER_CLOCKWISE) == pytest.approx((-1.0, 0.0))
        # polar angle decreases (cw) / increases (ccw) along the flow
        for s, sign in ((CLOCKWISE, -1), (COUNTER_CLOCKWISE, 1)):
            p = np.array([1.0, 0.0])
            q = p + 1e-3 * np.array(field(*p, 1.0, 2.0, s))
            assert np.sign(math.atan2(q[1], q[0])) == sign

    @given(xs=st.floats(-3, 3), ys=st.floats(-3, 3), s=st.sampled_from([1, -1]))
    def test_jacobian_matches_finite_differences(self, xs, ys, s):
        h = 1e-6
        j11, j12, j21, j22 = field_jacobian(xs, ys, 1.2, 1.5, s)
        fx1, fy1 = field(xs + h, ys, 1.2, 1.5, s)
        fx0, fy0 = field(xs - h, ys, 1.2, 1.5, s)
        gx1, gy1 = field(xs, ys + h, 1.2, 1.5, s)
        gx0, gy0 = field(xs, ys - h, 1.2, 1.5, s)
        np.testing.assert_allclose(
            [j11, j12, j21, j22],
            [(fx1 - fx0) / (2 * h), (gx1 - gx0) / (2 * h), (fy1 - fy0) / (2 * h), (gy1 - gy0) / (2 * h)],
            rtol=1e-4,
            atol=1e-4,
        )

    @given(xs=st.floats(-2, 2), ys=st.floats(-2, 2), theta=st.floats(-3, 3), s=st.sampled_from([1, -1]))
    def test_exact_heading_rate_matches_finite_difference(self, xs, ys, theta, s):
        if math.hypot(xs, ys) < 0.1:
            return
        v, h = 0.5, 1e-6
        rate = heading_rate(xs, ys, theta, v, 1.0, 2.0, s)
        ahead = desired_heading(xs + v * math.cos(theta) * h, ys + v * math.sin(theta) * h, 1.0, 2.0, s)
        behind = desired_heading(xs - v * math.cos(theta) * h, ys - v * math.sin(theta) * h, 1.0, 2.0, s)
        assert rate == pytest.approx(wrap_angle(ahead - behind) / (2 * h), rel=1e-3, abs=1e-3)

    def test_heading_error_decays_exponentially_under_the_orientation_law(self):
        cfg = LimitCycleConfig(k_p=5.0, min_speed_ratio=1.0)  # constant speed: the law alone
        centre, r_c, s = (0.0, 0.0), 1.0, CLOCKWISE
        pose = (0.0, 1.8, 1.0)
        errors = []
        for _ in range(300):
            v, w, V2 = limit_cycle_command(pose, centre, r_c, s, 0.5, 1e9, cfg)
            errors.append(math.sqrt(2 * V2))
            pose = unicycle_step(pose, v, w, 0.001)
        # theta_e(t) = theta_e(0) exp(-K_p t)
        t = 0.001 * np.arange(len(errors))
        np.testing.assert_allclose(errors, errors[0] * np.exp(-5.0 * t), rtol=2e-2, atol=1e-6)

    def test_robot_settles_on_the_orbit_in_the_right_sense(self):
        cfg = LimitCycleConfig()
        for s in (CLOCKWISE, COUNTER_CLOCKWISE):
            pose, angles = (2.0, 0.0, math.pi / 2), []
            for _ in range(4000):
                v, w, _ = limit_cycle_command(pose, (0.0, 0.0), 1.0, s, 0.5, 2.0, cfg)
                pose = unicycle_step(pose, v, w, 0.01)
                angles.append(math.atan2(pose[1], pose[0]))
            assert math.hypot(pose[0], pose[1]) == pytest.approx(1.0, abs=0.02)
            swept = np.sum(np.vectorize(wrap_angle)(np.diff(angles)))
            assert np.sign(swept) == -s  # phi_dot = -s


class TestDirectionRule:
    def test_clockwise_when_obstacle_right_of_the_line(self):
        # robot at origin, target at (10, 0); obstacle slightly below the line (to the right)
        assert avoidance_direction((0.0, 0.0), (5.0, -0.3), (10.0, 0.0)) == CLOCKWISE

    def test_counter_clockwise_when_obstacle_left_of_the_line(self):
        assert avoidance_direction((0.0, 0.0), (5.0, 0.3), (10.0, 0.0)) == COUNTER_CLOCKWISE

    def test_head_on_is_clockwise(self):
        assert avoidance_direction((0.0, 0.0), (5.0, 0.0), (10.0, 0.0)) == CLOCKWISE


def test_a_heading_enters_a_disc_ahead_and_not_one_behind_or_beside():
    from mca_gym.controllers.supervisor import any_heading_intrusion, heading_intrusion

    # heading +x from the origin, 2 m of lookahead
    assert heading_intrusion(1.5, 0.3, 1.0, 0.0, 0.5, 2.0) == pytest.approx(0.2)  # passes 0.3 m from the centre
    assert heading_intrusion(-1.0, 0.0, 1.0, 0.0, 0.5, 2.0) == pytest.approx(-0.5)  # behind: closest at the start
    assert heading_intrusion(3.0, 0.0, 1.0, 0.0, 0.5, 2.0) == pytest.approx(-0.5)  # beyond the lookahead
    discs = np.array([[-1.0, 0.0, 0.5], [3.0, 0.0, 0.5], [1.5, 0.3, 0.2]])
    assert not any_heading_intrusion(0.0, 0.0, 1.0, 0.0, discs, 0.0, 2.0)  # 0.3 m from the path, radius 0.2
    assert any_heading_intrusion(0.0, 0.0, 1.0, 0.0, discs, 0.15, 2.0)  # grown by 0.15: 0.35 > 0.3
    assert not any_heading_intrusion(0.0, 0.0, 1.0, 0.0, np.zeros((0, 3)), 1.0, 2.0)


@settings(max_examples=200)
@given(
    st.lists(st.tuples(*[st.floats(-5, 5)] * 2, st.floats(0.05, 1.5)), max_size=8),
    st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi), st.floats(0, 0.5), st.floats(0, 3),
)  # fmt: skip
def test_the_batched_heading_test_is_the_scalar_one_disc_by_disc(discs, x, y, theta, margin, lookahead):
    from mca_gym.controllers.supervisor import any_heading_intrusion, heading_intrusion

    c, s = math.cos(theta), math.sin(theta)
    scalar = any(heading_intrusion(ox - x, oy - y, c, s, r + margin, lookahead) > 0.0 for ox, oy, r in discs)
    assert any_heading_intrusion(x, y, c, s, np.array(discs, dtype=float).reshape(-1, 3), margin, lookahead) == scalar
