"""The reactive classics (DWA, APF): their rules on hand-made geometry, and their runs through the loops."""

import math

import gymnasium as gym
import numpy as np
import pytest
from mca_gym.baselines import make_policy
from mca_gym.baselines.apf import APFConfig, APFState, apf_force, stuck_check
from mca_gym.baselines.dwa import DWAConfig, DWAPolicy, dwa_commands
from mca_gym.baselines.local import sensed_obstacles

import mca_gym  # noqa: F401
from mca_gym.batch import swept_arc_contact, swept_contact
from mca_gym.config import RobotConfig
from mca_gym.evaluation import run_episodes
from mca_gym.metrics import time_scores

ROBOT = RobotConfig()


def one(centres, radii):
    """Sensed obstacles of one env as the kernels take them."""
    c = np.array(centres, float).reshape(1, -1, 2)
    r = np.array(radii, float).reshape(1, -1)
    return c, r, np.ones(r.shape, bool)


def grids(cfg):
    env = gym.make("MCA-LimitCycle-v0")
    policy = DWAPolicy(env, cfg)
    return policy._grid_v, policy._grid_w


def test_dwa_drives_straight_at_full_speed_in_free_space():
    cfg = DWAConfig()
    v, w = dwa_commands(
        np.array([0.5]), np.array([0.0]), np.array([[5.0, 0.0]]), np.array([0.2]),
        *one([[50.0, 50.0]], [0.1]), *grids(cfg), ROBOT, cfg,
    )  # fmt: skip
    assert v[0] == pytest.approx(0.5) and w[0] == pytest.approx(0.0)


@pytest.mark.parametrize("speed", [0.5, 0.3, 0.1])
def test_dwa_only_sends_commands_it_can_brake_from(speed):
    """Obstacle straight ahead: the chosen arc's distance to contact allows stopping (v <= sqrt(2 d a_max)).

    (It may still head for the obstacle while it can brake in time: the paper's admissibility.)
    """
    cfg = DWAConfig()
    centres, radii, valid = one([[0.7, 0.0]], [0.2])
    v, w = dwa_commands(
        np.array([speed]), np.array([0.0]), np.array([[5.0, 0.0]]), np.array([0.2]),
        centres, radii, valid, *grids(cfg), ROBOT, cfg,
    )  # fmt: skip
    reach = np.array([0.2 + cfg.margin])
    if abs(w[0] * cfg.horizon) < 1e-9:
        end = v * cfg.horizon
        alpha = swept_contact(np.zeros(1), np.zeros(1), end, np.zeros(1), centres, radii, reach, valid)
    else:
        alpha = swept_arc_contact(
            np.zeros(1), np.zeros(1), np.zeros(1), v, w, cfg.horizon, centres, radii, reach, valid
        )
    dist = v[0] * cfg.horizon * alpha[0] if alpha[0] < np.inf else cfg.clearance_cap
    assert alpha[0] > 0 and v[0] <= math.sqrt(2 * dist * ROBOT.a_max) + 1e-12


def test_dwa_turns_in_place_when_it_cannot_move():
    """At rest within the margin of obstacles ahead: no command is admissible, so the stuck rule turns it."""
    cfg = DWAConfig()
    ring = [[0.26 * math.cos(a), 0.26 * math.sin(a)] for a in np.linspace(-1.2, 1.2, 9)]
    v, w = dwa_commands(
        np.array([0.0]), np.array([0.0]), np.array([[5.0, 0.0]]), np.array([0.2]),
        *one(ring, [0.05] * 9), *grids(cfg), ROBOT, cfg,
    )  # fmt: skip
    assert v[0] == 0.0 and w[0] == -ROBOT.w_max


def test_apf_forces_follow_khatib():
    cfg = APFConfig(k_att=1.0, d_star=1.0, k_rep=0.05, rho0=0.8)
    fx, fy = apf_force(np.array([[4.0, 0.0]]), *one([[50.0, 0.0]], [0.1]), np.array([0.2]), cfg)
    assert (fx[0], fy[0]) == pytest.approx((1.0, 0.0))  # conic: magnitude k_att d_star beyond d_star
    fx, fy = apf_force(np.array([[0.5, 0.0]]), *one([[50.0, 0.0]], [0.1]), np.array([0.2]), cfg)
    assert (fx[0], fy[0]) == pytest.approx((0.5, 0.0))  # quadratic inside
    gap = 0.3
    fx, fy = apf_force(np.array([[0.0, 0.0]]), *one([[0.0, 0.4 + gap]], [0.2]), np.array([0.2]), cfg)
    expected = cfg.k_rep * (1 / gap - 1 / cfg.rho0) / gap**2
    assert fx[0] == pytest.approx(0.0, abs=1e-12) and fy[0] == pytest.approx(-expected)  # away from the obstacle
    fx, fy = apf_force(np.array([[0.0, 0.0]]), *one([[0.0, 0.4 + cfg.rho0 + 0.01]], [0.2]), np.array([0.2]), cfg)
    assert fy[0] == 0.0  # beyond the influence distance


def test_apf_leaves_a_virtual_obstacle_where_it_stalls():
    cfg = APFConfig(stuck_time=1.0, stuck_progress=0.1)
    state = APFState.empty(2, cfg.max_virtual)
    state.started[:] = True
    state.pose[:] = [[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]]
    for k in range(12):  # env 0 stalls at 5 m; env 1 gains 0.2 m per step
        stuck_check(state, np.array([5.0, 5.0 - 0.2 * k]), 0.1, cfg)
    assert state.count.tolist() == [1, 0]
    assert state.virtual[0, 0].tolist() == [1.0, 2.0]


def test_lidar_returns_on_slot_circles_are_not_points_twice():
    env = gym.make("MCA-LimitCycle-v0")
    obs, _ = env.reset(seed=0)
    layout = env.unwrapped.layout
    decoded = layout.decode(obs[None])
    centres, radii, valid = sensed_obstacles(decoded, layout)
    k = layout.sensor.n_obstacles
    points = centres[0, k:][valid[0, k:]]
    circles = decoded["obstacles"][0][decoded["obstacle_mask"][0]]
    for c in circles:  # no kept return lies on a slot circle
        assert np.all(np.abs(np.hypot(*(points - c[:2]).T) - c[2]) > 1e-3)


@pytest.mark.parametrize("name", ["dwa", "apf", "random"])
def test_runs_are_the_same_in_any_batch(name):
    """Deterministic and batch-independent: the records of 6 episodes with 1 and with 3 envs at once."""
    records = {}
    for n in (1, 3):
        envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=n, autoreset_mode="Disabled")
        records[n] = [r.metrics for r in run_episodes(envs, make_policy(name, envs), seeds=range(6))]
    assert records[1] == records[3]
    assert all(m.steps > 0 for m in records[1])


@pytest.mark.parametrize("name", ["dwa", "apf"])
def test_they_refuse_the_supervisor_task(name):
    with pytest.raises(ValueError, match="flat ids"):
        make_policy(name, gym.make("MCA-LimitCycle-Supervisor-v0"))


def test_barn_and_sct_by_hand():
    # L* = 5 m at v_max 0.5 m/s: OT = 10 s; T* = 10 + 0.5 / 2 = 10.25 s (a_max 1 m/s^2)
    assert time_scores(True, 30.0, 5.0, 0.5, 1.0) == pytest.approx((10 / 30, 10.25 / 30))
    assert time_scores(True, 12.0, 5.0, 0.5, 1.0) == pytest.approx((10 / 20, 10.25 / 12))  # clipped at 2 OT
    assert time_scores(True, 100.0, 5.0, 0.5, 1.0) == pytest.approx((10 / 80, 10.25 / 100))  # clipped at 8 OT
    assert time_scores(False, 12.0, 5.0, 0.5, 1.0) == (0.0, 0.0)
    short = time_scores(True, 1.0, 0.1, 0.5, 1.0)[1]  # 0.1 m < v_max^2 / 2 a_max: T* = sqrt(2 L / a)
    assert short == pytest.approx(math.sqrt(0.2) / 1.0)
    assert all(math.isnan(x) for x in time_scores(True, 1.0, 0.0, 0.5, 1.0))
