"""The batched core against the single env: same episodes, same geometry, same refusals."""

import gymnasium as gym
import numpy as np
import pymunk
import pytest
from gymnasium.vector import AutoresetMode

import mca_gym  # noqa: F401
from mca_gym import validation as check
from mca_gym.actions import to_command, to_commands
from mca_gym.batch import drive, settle, swept_contact, unicycle_chord
from mca_gym.config import EnvConfig, RewardConfig
from mca_gym.metrics import track_step
from mca_gym.policies import ExpertPolicy
from mca_gym.rewards import step_terms, weights_of
from mca_gym.robot import limit_command, unicycle_displacement
from mca_gym.sensors import BatchSensors, Sensors
from mca_gym.vector import MCAVectorEnv
from mca_gym.vector_supervisor import MCASupervisorVectorEnv


def _lockstep(env_id, n, seed, steps, actions_for, **kwargs):
    """Step a vector env and n single envs (both made with ``kwargs``) with the same actions; returns outcome counts."""
    vec = gym.make_vec(env_id, num_envs=n, **kwargs)
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    obs_v, _ = vec.reset(seed=seed)
    obs_s = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs_v, obs_s)
    pending = np.zeros(n, dtype=bool)
    outcomes = {"success": 0, "collision": 0, "out_of_bounds": 0, "timeout": 0}
    for t in range(steps):
        actions = actions_for(t, obs_v)
        obs_v, rew_v, term_v, trunc_v, info_v = vec.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # next-step autoreset: the vector env resets this sub-env now
                obs, _ = env.reset()
                reward, terminated, truncated = 0.0, False, False
            else:
                obs, reward, terminated, truncated, info = env.step(actions[i])
                if terminated or truncated:
                    kind = next((k for k in ("is_success", "collision", "out_of_bounds") if info[k]), "timeout")
                    outcomes[kind.replace("is_", "")] += 1
                    assert info_v["_episode"][i] and info_v["episode"]["l"][i] == info_v["episode_metrics"]["steps"][i]
            np.testing.assert_allclose(obs_v[i], obs, atol=1e-5, err_msg=f"step {t} env {i}")
            assert rew_v[i] == pytest.approx(reward, abs=1e-9)
            assert (term_v[i], trunc_v[i]) == (terminated, truncated), f"step {t} env {i}"
            pending[i] = terminated or truncated
    return outcomes


def _random_actions(n, seed, forward_bias=True):
    rng = np.random.default_rng(seed)

    def actions(t, obs):
        a = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
        if forward_bias:
            a[:, 0] = np.abs(a[:, 0])
        return a

    return actions


def test_random_actions_give_the_single_envs_episodes():
    outcomes = _lockstep("MCA-LimitCycle-v0", 16, 100, 900, _random_actions(16, 0))
    assert outcomes["collision"] > 5 and outcomes["out_of_bounds"] > 0  # both endings were exercised


def test_a_whole_map_sensor_gives_the_single_envs_episodes():
    sensor = {"n_obstacles": 12, "obstacle_range": 16.0}
    outcomes = _lockstep("MCA-LimitCycle-Dense-v0", 8, 300, 300, _random_actions(8, 3), config={"sensor": sensor})
    assert outcomes["collision"] > 0


def test_a_gap_sensor_gives_the_single_envs_episodes():
    rng = np.random.default_rng(5)  # the supervisor ids: the previous controller follows the gaps

    def modes(t, obs):
        return rng.integers(0, 3, 8) if t % 10 == 0 else np.argmax(obs[:, -3:], axis=1)

    config = {"sensor": {"gap_range": 2.0}}
    outcomes = _lockstep("MCA-LimitCycle-Supervisor-Dense-v0", 8, 40, 400, modes, config=config)
    assert sum(outcomes.values()) > 0


def test_slow_random_actions_reach_the_time_limit():
    rng = np.random.default_rng(2)

    def crawl(t, obs):
        a = rng.uniform(-1.0, 1.0, (4, 2)).astype(np.float32)
        a[:, 0] = -0.9  # 0.025 m/s: nowhere near an obstacle in 600 steps
        return a

    outcomes = _lockstep("MCA-LimitCycle-v0", 4, 7, 1210, crawl)
    assert sum(outcomes.values()) == 8 and outcomes["timeout"] >= 6


def test_expert_actions_give_the_single_envs_episodes():
    n = 8
    expert = ExpertPolicy(next_step_autoreset=True)
    state, starts = None, np.ones(n, dtype=bool)
    # episode starts as SB3 passes them: the done flags of the previous step
    env_id = "MCA-LimitCycle-v0"
    vec = gym.make_vec(env_id, num_envs=n)
    singles = [gym.make(env_id) for _ in range(n)]
    obs_v, _ = vec.reset(seed=40)
    for i, e in enumerate(singles):
        e.reset(seed=40 + i)
    pending = np.zeros(n, dtype=bool)
    successes = 0
    for _ in range(700):
        act, state = expert.predict(obs_v, state, starts)
        obs_v, rew_v, term_v, trunc_v, _ = vec.step(act)
        for i, env in enumerate(singles):
            if pending[i]:
                obs, _ = env.reset()
                reward, terminated, truncated, success = 0.0, False, False, False
            else:
                obs, reward, terminated, truncated, info = env.step(act[i])
                success = info["is_success"]
            np.testing.assert_allclose(obs_v[i], obs, atol=1e-5)
            assert rew_v[i] == pytest.approx(reward, abs=1e-9) and term_v[i] == terminated
            successes += success
            pending[i] = terminated or truncated
        starts = term_v | trunc_v
    assert successes >= 8  # each sub-env finished at least one episode, and the next started right


def test_supervisor_task_gives_the_single_envs_episodes():
    rng = np.random.default_rng(3)
    held = rng.integers(0, 3, 8)

    def modes(t, obs):
        if t % 15 == 0:
            held[:] = rng.integers(0, 3, 8)
        return held.copy()

    outcomes = _lockstep("MCA-LimitCycle-Supervisor-v0", 8, 21, 700, modes)
    assert sum(outcomes.values()) > 8


def test_make_vec_returns_the_batched_core_and_sync_still_wraps():
    vec = gym.make_vec("MCA-LimitCycle-v0", num_envs=3)
    assert isinstance(vec, MCAVectorEnv) and vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert vec.max_episode_steps == 600 and vec.observation_space.shape == (3, 58)
    assert isinstance(gym.make_vec("MCA-LimitCycle-Supervisor-v0", num_envs=2), MCASupervisorVectorEnv)
    sync = gym.make_vec("MCA-LimitCycle-v0", num_envs=2, vectorization_mode="sync")
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    same = gym.make_vec("MCA-LimitCycle-v0", num_envs=2, autoreset_mode="SameStep")
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP


def test_same_step_autoreset_returns_the_final_observation():
    ahead = {"obstacles": [[5.0, 5.0, 0.5]], "start": [1.0, 5.0, 0.0], "goal": [9.0, 5.0]}
    env = MCAVectorEnv(2, autoreset_mode=AutoresetMode.SAME_STEP, scenario=ahead)
    env.reset(seed=0)
    reference = gym.make("MCA-LimitCycle-v0", scenario=ahead)
    ref_obs, _ = reference.reset(seed=0)
    for _ in range(150):  # straight at the obstacle: a collision
        obs, _, terminated, _, info = env.step(np.tile([1.0, 0.0], (2, 1)))
        ref_obs, *_, ref_terminated, _, _ = reference.step(np.array([1.0, 0.0], np.float32))
        if terminated.any():
            break
    assert terminated.all() and ref_terminated and info["_final_obs"].all()
    np.testing.assert_allclose(info["final_obs"][0], ref_obs, atol=1e-5)
    assert info["final_info"]["collision"].all() and not info["collision"].any()  # rows are the new episodes'
    weight = env.config.reward.collision
    np.testing.assert_array_equal(info["final_info"]["reward_terms"]["collision"], [weight, weight])
    np.testing.assert_array_equal(info["reward_terms"]["collision"], [0.0, 0.0])
    np.testing.assert_array_equal(obs[0], reference.reset()[0])


def test_scenarios_option_and_reset_mask():
    env = MCAVectorEnv(3)
    env.reset(seed=0)
    before = env.scenarios
    custom = {"obstacles": [[5.0, 5.0, 0.5]], "start": [1.0, 5.0, 0.0], "goal": [9.0, 5.0]}
    env.reset(options={"scenarios": [None, custom, "report-two-obstacles"], "reset_mask": np.array([0, 1, 1], bool)})
    after = env.scenarios
    assert after[0] is before[0] and after[1].obstacles == ((5.0, 5.0, 0.5),)
    assert after[2].name == "report-two-obstacles" and env.poses[2, 0] == 5.0
    obs, poses = env.reset(options={"reset_mask": np.zeros(3, bool)})[0], env.poses  # resets nothing
    assert env.scenarios == after and np.array_equal(poses, env.poses) and obs.shape == (3, env.layout.size)


@pytest.mark.parametrize(
    ("actions", "match"),
    [
        (np.zeros((2, 2)), r"shape \(3, 2\)"),
        (np.array([[0, 0], [np.nan, 0], [0, np.inf]]), r"row\(s\) \[1, 2\]"),
        ([["a", "b"]] * 3, "numbers"),
    ],
)
def test_bad_actions_are_refused_before_anything_moves(actions, match):
    env = MCAVectorEnv(3)
    obs, _ = env.reset(seed=1)
    poses = env.poses
    with pytest.raises(ValueError, match=match):
        env.step(actions)
    np.testing.assert_array_equal(env.poses, poses)


def test_a_bad_scenario_list_names_the_index_and_changes_nothing():
    env = MCAVectorEnv(3)
    env.reset(seed=1)
    before = env.scenarios
    inside = {"obstacles": [[1.0, 5.0, 0.5]], "start": [1.0, 5.0, 0.0], "goal": [9.0, 5.0]}
    with pytest.raises(ValueError, match=r"scenarios'\]\[2\]"):
        env.reset(seed=9, options={"scenarios": [None, "report-one-obstacle", inside]})
    with pytest.raises(ValueError, match="list of 3"):
        env.reset(options={"scenarios": ["report-one-obstacle"]})
    assert env.scenarios == before
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=[1, 2])
    for seed, message in ((-1, "seed must be an integer in"), ([1, True, 2], r"seed\[1\]"), (1.0, "integer")):
        with pytest.raises(ValueError, match=message):
            env.reset(seed=seed)
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.array([1, 0, 1])})
    assert env.scenarios == before
    assert check.seeds(5, 3) == [5, 6, 7] and check.seeds(None, 2) == [None, None]
    assert check.seeds([None, np.int64(4)], 2) == [None, 4]
    supervisor = MCASupervisorVectorEnv(2)
    supervisor.reset(seed=0)
    poses = supervisor.poses
    with pytest.raises(ValueError, match=r"row\(s\) \[1\]"):
        supervisor.step(np.array([0, 3]))
    np.testing.assert_array_equal(supervisor.poses, poses)


def test_step_before_reset_and_bad_arguments():
    with pytest.raises(RuntimeError, match="reset"):
        MCAVectorEnv(2).step(np.zeros((2, 2)))
    for kwargs in (
        {"num_envs": 0},
        {"num_envs": 2, "autoreset_mode": "Later"},
        {"num_envs": 2, "max_episode_steps": 0},
    ):
        with pytest.raises(ValueError):
            MCAVectorEnv(**kwargs)


def test_swept_contact_is_pymunks_segment_query():
    rng = np.random.default_rng(0)
    n, m = 400, 3
    centres = rng.uniform(2.0, 8.0, (n, m, 2))
    radii = rng.uniform(0.05, 1.0, (n, m))
    robot = rng.uniform(0.1, 0.4, n)
    a = rng.uniform(0.0, 10.0, (n, 2))
    b = a + rng.normal(0.0, 1.5, (n, 2)) * (rng.random((n, 1)) < 0.9)  # some zero-length sweeps
    alpha = swept_contact(a[:, 0], a[:, 1], b[:, 0], b[:, 1], centres, radii, robot, np.ones((n, m), bool))
    hits = 0
    for i in range(n):
        space = pymunk.Space()
        for (x, y), r in zip(centres[i], radii[i], strict=True):
            space.add(pymunk.Circle(space.static_body, r, offset=(x, y)))
        hit = space.segment_query_first(tuple(a[i]), tuple(b[i]), robot[i], pymunk.ShapeFilter())
        assert (hit is None) == np.isinf(alpha[i]), i
        if hit is not None:
            assert hit.alpha == alpha[i]  # bit for bit
            hits += 1
    assert 50 < hits < n


def test_drive_limits_the_commands_and_tests_the_bounds_per_world():
    rng = np.random.default_rng(4)
    n, r = 300, EnvConfig().robot
    pose = np.column_stack([rng.uniform(-0.5, 10.5, n), rng.uniform(-0.5, 10.5, n), rng.uniform(-4, 4, n)])
    v, w = rng.uniform(0, 0.5, n), rng.uniform(-2, 2, n)
    v_cmd, w_cmd = rng.uniform(-0.2, 0.8, n), rng.uniform(-3, 3, n)
    active = rng.random(n) < 0.8
    empty = np.zeros((n, 0, 2)), np.zeros((n, 0)), np.full(n, 0.2), np.zeros((n, 0), bool)
    moved, v_d, w_d = pose.copy(), v.copy(), w.copy()
    limits = (r.v_max, r.w_max, r.a_max, r.alpha_max)
    bounds = np.tile([0.0, 0.0, 10.0, 10.0], (n, 1))
    collided, travelled, inside = drive(moved, v_d, w_d, v_cmd, w_cmd, limits, 0.1, 4, *empty, bounds, active)
    assert not collided.any()
    for k in range(n):
        expected = limit_command(v[k], w[k], v_cmd[k], w_cmd[k], 0.1, *limits) if active[k] else (v[k], w[k])
        assert (v_d[k], w_d[k]) == expected  # bit for bit
        assert inside[k] == (0.0 <= moved[k, 0] <= 10.0 and 0.0 <= moved[k, 1] <= 10.0)
        if not active[k]:
            assert travelled[k] == 0.0 and (moved[k] == pose[k]).all()


def test_settle_is_the_single_env_step_per_world_and_leaves_the_inactive_ones():
    rng = np.random.default_rng(5)
    n = 400
    active, collided, inside = rng.random(n) < 0.8, rng.random(n) < 0.1, rng.random(n) < 0.9
    travelled, w = rng.uniform(0, 0.05, n), rng.uniform(-2, 2, n)
    previous, distance, clearance = rng.uniform(0, 2, n), rng.uniform(0, 2, n), rng.uniform(-0.1, 1, n)
    narrow = rng.uniform(0, 1, n)
    weights = weights_of(RewardConfig(proximity=-0.3, narrow_gap=-0.2))
    counts = (rng.integers(0, 50, n), rng.uniform(0, 5, n), rng.integers(0, 5, n), rng.integers(-1, 2, n))
    flags = tuple(rng.random(n) < 0.5 for _ in range(3))
    before = [c.copy() for c in counts], [f.copy() for f in flags]
    terms = np.full((7, n), np.nan)
    terminated, reward = settle(
        active, collided, inside, travelled, w, previous, distance, clearance, narrow, 0.25, weights, 0.2, counts,
        flags, terms,
    )  # fmt: skip
    for k in range(n):
        if not active[k]:
            assert (terms[:6, k] == 0.0).all() and reward[k] == 0.0 and not terminated[k]
            assert all(c[k] == b[k] for c, b in zip(counts, before[0], strict=True))
            assert all(f[k] == b[k] for f, b in zip(flags, before[1], strict=True))
            continue
        step = track_step(
            *(int(b[k]) if b.dtype.kind == "i" else float(b[k]) for b in before[0]), travelled[k], w[k], 0.2
        )
        assert tuple(c[k] for c in counts) == step
        out = bool(not collided[k] and not inside[k])
        success = bool(not (collided[k] or out) and distance[k] <= 0.25)
        assert (flags[0][k], flags[1][k], flags[2][k]) == (success, collided[k], out)
        failed = bool(collided[k] or out)
        expected = step_terms(*weights, previous[k], distance[k], failed, success, clearance[k], narrow[k])
        assert tuple(terms[:6, k]) == expected  # bit for bit
        assert reward[k] == ((((expected[0] + expected[1]) + expected[2]) + expected[3]) + expected[4]) + expected[5]
        assert terminated[k] == (success or collided[k] or out)
    assert np.isnan(terms[6]).all()  # rows past the task's six are the caller's


def test_chord_and_sensors_match_the_scalar_forms():
    rng = np.random.default_rng(1)
    theta, v, w = rng.uniform(-4, 4, 200), rng.uniform(0, 0.5, 200), rng.uniform(-2, 2, 200)
    w[:20] = 0.0
    dx, dy = unicycle_chord(theta, v, w, 0.1)
    for k in range(200):
        assert (dx[k], dy[k]) == unicycle_displacement(theta[k], v[k], w[k], 0.1)  # bit for bit
    r = EnvConfig().robot
    actions = rng.uniform(-1.5, 1.5, (200, 2))
    v_a, w_a = to_commands(actions, r, len(actions))
    assert all((v_a[k], w_a[k]) == to_command(actions[k], r) for k in range(200))
    cfg = EnvConfig()
    scalar, batch = Sensors(cfg.sensor, cfg.robot), BatchSensors(cfg.sensor, cfg.robot)
    env = gym.make("MCA-LimitCycle-Dense-v0")
    for seed in range(20):
        env.reset(seed=seed)
        s = env.unwrapped.scenario
        obstacles = s.obstacle_array
        scalar.set_scene(obstacles, s.goal, s.bounds, s.robot_radius)
        pose = np.array([[*rng.uniform(0, 10, 2), rng.uniform(-7, 7)]])
        pad = np.zeros((1, len(obstacles) + 2, 3))
        pad[0, : len(obstacles)] = obstacles
        valid = np.zeros((1, len(obstacles) + 2), bool)
        valid[0, : len(obstacles)] = True
        obs_b, surface_b, dist_b = np.full((1, batch.layout.size), np.nan, np.float32), np.zeros(1), np.zeros(1)
        batch.observe(
            obs_b, surface_b, dist_b, np.ones(1, bool), pose, np.array([0.3]), np.array([-1.0]), np.array([s.goal]),
            np.array([s.bounds]), np.array([s.robot_radius]), pad[..., :2], pad[..., 2], valid,
        )  # fmt: skip
        obs_s, surface_s, dist_s = scalar.observe(*pose[0], 0.3, -1.0)
        assert np.array_equal(obs_b[0], obs_s)  # one function: the same bits, padding or not
        assert (surface_b[0], dist_b[0]) == (surface_s, dist_s)


def test_evaluation_records_do_not_depend_on_the_batch_size():
    from mca_gym.baselines import make_policy

    from mca_gym.evaluation import run_episodes

    seeds = list(range(300, 310))
    by_size = {}
    for n in (1, 4):
        for name in ("expert", "glc"):
            envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=n, autoreset_mode="Disabled")
            records = run_episodes(envs, make_policy(name, envs), seeds)
            series = [(r.trajectory, r.modes, r.lyapunov, r.v, r.w) for r in records]
            by_size[n, name] = [(r.metrics, *[a.tolist() for a in s]) for r, s in zip(records, series, strict=True)]
    for name in ("expert", "glc"):
        assert by_size[1, name] == by_size[4, name]  # bit for bit (one world's 1,700 steps outgrow the tape's rows)
    assert all(m.success and m.switches > 0 for m, *_ in by_size[1, "expert"])


def test_expert_switches_reach_the_records_through_the_vector_env():
    from mca_gym.evaluation import run_episode, run_episodes

    envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=3, autoreset_mode="Disabled")
    vector = run_episodes(envs, ExpertPolicy.for_env(envs), [5, 6, 7])
    env = gym.make("MCA-LimitCycle-v0")
    single = [run_episode(env, ExpertPolicy.for_env(env), seed=s) for s in (5, 6, 7)]
    for a, b in zip(vector, single, strict=True):
        assert a.metrics.switches == b.metrics.switches > 0
        assert a.metrics.obstacles_avoided == b.metrics.obstacles_avoided
        np.testing.assert_allclose(a.trajectory, b.trajectory, atol=1e-9)
        np.testing.assert_array_equal(a.modes, b.modes)
