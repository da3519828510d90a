import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mca_gym.robot import (
    euler_step,
    limit_command,
    offset_jacobian,
    offset_jacobian_inverse,
    offset_point,
    rate_limit,
    unicycle_step,
    wrap_angle,
)

angles = st.floats(-10.0, 10.0)
lengths = st.floats(0.01, 1.0)


class TestOffsetPoint:
    @given(theta=angles, l1=lengths, l2=st.floats(-1.0, 1.0))
    def test_det_m_is_l1(self, theta, l1, l2):
        assert np.linalg.det(offset_jacobian(theta, l1, l2)) == pytest.approx(l1, abs=1e-12)

    @given(theta=angles, l1=lengths, l2=st.floats(-1.0, 1.0))
    def test_inverse_is_exact(self, theta, l1, l2):
        product = offset_jacobian_inverse(theta, l1, l2) @ offset_jacobian(theta, l1, l2)
        np.testing.assert_allclose(product, np.eye(2), atol=1e-9)

    def test_inverse_refuses_axle_point(self):
        with pytest.raises(ValueError, match="l1 != 0"):
            offset_jacobian_inverse(0.3, 0.0, 0.1)

    @given(theta=angles, v=st.floats(0.0, 1.0), w=st.floats(-2.0, 2.0), l1=lengths, l2=st.floats(-0.5, 0.5))
    def test_finite_difference_velocity_matches_m(self, theta, v, w, l1, l2):
        pose = (1.0, -2.0, theta)
        h = 1e-6
        p0 = np.array(offset_point(pose, l1, l2))
        p1 = np.array(offset_point(unicycle_step(pose, v, w, h), l1, l2))
        np.testing.assert_allclose((p1 - p0) / h, offset_jacobian(theta, l1, l2) @ [v, w], atol=1e-5)

    def test_offset_point_geometry(self):
        # l1 ahead, l2 to the left of a robot facing +y
        assert offset_point((1.0, 1.0, math.pi / 2), 0.4, 0.1) == pytest.approx((0.9, 1.4))


class TestUnicycle:
    def test_straight_line(self):
        assert unicycle_step((0.0, 0.0, 0.0), 1.0, 0.0, 2.0) == pytest.approx((2.0, 0.0, 0.0))

    def test_pure_rotation(self):
        assert unicycle_step((1.0, 2.0, 0.5), 0.0, 1.5, 2.0) == pytest.approx((1.0, 2.0, 3.5))

    def test_arc_stays_on_circle_of_radius_v_over_w(self):
        v, w = 0.5, 2.0
        pose = (0.0, 0.0, 0.0)  # circle centre at (0, v/w)
        for _ in range(37):
            pose = unicycle_step(pose, v, w, 0.1)
            assert math.hypot(pose[0], pose[1] - v / w) == pytest.approx(v / w, abs=1e-12)

    def test_euler_converges_to_exact(self):
        exact = unicycle_step((0.0, 0.0, 0.3), 0.5, 1.0, 1.0)
        errors = []
        for n in (10, 100):
            pose = (0.0, 0.0, 0.3)
            for _ in range(n):
                pose = euler_step(pose, 0.5, 1.0, 1.0 / n)
            errors.append(math.dist(pose[:2], exact[:2]))
        assert errors[1] < errors[0] / 8  # first order: 10x finer step, ~10x smaller error

    @pytest.mark.parametrize(
        "angle, wrapped", [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi / 2, -math.pi / 2)]
    )
    def test_wrap_angle(self, angle, wrapped):
        assert wrap_angle(angle) == pytest.approx(wrapped)


class TestLimits:
    def test_rate_limit(self):
        assert rate_limit(0.0, 1.0, 2.0, 0.1) == pytest.approx(0.2)
        assert rate_limit(0.0, -1.0, 2.0, 0.1) == pytest.approx(-0.2)
        assert rate_limit(0.0, 0.05, 2.0, 0.1) == pytest.approx(0.05)

    def test_limit_command_saturates_then_rate_limits(self):
        v, w = limit_command(0.0, 0.0, 9.0, -9.0, 0.1, v_max=0.5, w_max=2.0, a_max=1.0, alpha_max=4.0)
        assert (v, w) == pytest.approx((0.1, -0.4))
        v, w = limit_command(0.5, 2.0, 9.0, 9.0, 0.1, v_max=0.5, w_max=2.0, a_max=1.0, alpha_max=4.0)
        assert (v, w) == pytest.approx((0.5, 2.0))
        v, _ = limit_command(0.05, 0.0, -1.0, 0.0, 0.1, v_max=0.5, w_max=2.0, a_max=1.0, alpha_max=4.0)
        assert v == pytest.approx(0.0)  # no reversing
