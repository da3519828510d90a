import gymnasium as gym
import numpy as np
import pytest

from mca_gym.controllers.memory import MCAMemory
from mca_gym.controllers.mode import Mode
from mca_gym.evaluation import run_episode
from mca_gym.policies import ExpertPolicy, ExpertState


@pytest.fixture(scope="module")
def env():
    return gym.make("MCA-LimitCycle-v0")


def test_predict_unbatched_and_batched(env):
    policy = ExpertPolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs)
    assert action.shape == (2,) and action.dtype == np.float32 and env.action_space.contains(action)
    batch = np.stack([obs, obs, obs])
    actions, state = policy.predict(batch, state=None, episode_start=np.ones(3, bool))
    assert actions.shape == (3, 2) and all(env.action_space.contains(a) for a in actions)
    np.testing.assert_array_equal(actions[0], action)
    assert state.modes.shape == (3,) and set(state.modes) <= {0, 1, 2}


def test_episode_start_resets_memory(env):
    policy = ExpertPolicy.for_env(env)
    obs, _ = env.reset(seed=1)
    _, state = policy.predict(obs)
    for _ in range(20):
        obs, *_ = env.step(policy.predict(obs, state, np.zeros(1, bool))[0])
    assert state.memory.pose[0].any() and state.memory.count[0] > 0
    _, state = policy.predict(obs, state, np.ones(1, bool))
    assert not state.memory.pose[0].any() and state.memory.count[0] > 0  # remembers the start's obstacles only


def test_expert_is_deterministic(env):
    policy = ExpertPolicy.for_env(env)
    a = run_episode(env, policy, seed=5)
    b = run_episode(env, policy, seed=5)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    assert a.metrics == b.metrics


def test_bad_observation_is_rejected(env):
    policy = ExpertPolicy.for_env(env)
    with pytest.raises(ValueError, match="observation"):
        policy.predict(np.zeros(10))
    obs, _ = env.reset(seed=0)
    obs[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        policy.predict(obs)


def test_expert_solves_the_default_env():
    """Minigrid-style: success on >= 98% of 100 seeded episodes, no collision."""
    env = gym.make("MCA-LimitCycle-v0")
    policy = ExpertPolicy.for_env(env)
    results = [run_episode(env, policy, seed=seed).metrics for seed in range(100)]
    assert sum(m.collision for m in results) == 0
    assert sum(m.success for m in results) >= 98
    # the switch counts come from the policy's own modes (its state), through the evaluation loop
    assert all(m.switches >= 2 * (m.obstacles_avoided > 0) for m in results if m.success)


def test_pid_variant_acts(env):
    policy = ExpertPolicy.for_env(env, attraction="pid")
    record = run_episode(env, policy, seed=3)
    assert record.metrics.success


def test_expert_local_decides_sides_by_the_local_rule():
    from mca_gym.baselines import make_policy

    env = gym.make("MCA-LimitCycle-v0")
    local = make_policy("expert-local", env)
    assert local.config.direction_rule == "visible-extent"
    assert make_policy("expert", env).config.direction_rule == "shortest-side"
    # suite episode 15: the shortest path passes the first cluster counter-clockwise; the local rule
    # goes clockwise, later reverses (a blocked-side or stuck flip) and drives twice the optimum further
    a, b = (run_episode(env, make_policy(name, env), seed=15) for name in ("expert", "expert-local"))
    first = [next(Mode(m) for m in r.modes if m != Mode.ATTRACTION) for r in (a, b)]
    assert first == [Mode.AVOID_CCW, Mode.AVOID_CW]
    assert a.metrics.success and b.metrics.success and b.metrics.path_ratio > a.metrics.path_ratio + 1.0
    lone = gym.make("MCA-LimitCycle-v0", scenario="report-one-obstacle")  # one obstacle: both rules are sign(y')
    a, b = (run_episode(lone, make_policy(name, lone)).metrics for name in ("expert", "expert-local"))
    assert a.path_length == b.path_length and a.switches == b.switches


def test_expert_afresh_decides_the_side_at_every_avoiding_step(monkeypatch):
    """hold_direction=False re-runs rule 4's query every step it avoids; the held expert runs it once per cluster."""
    from mca_gym.baselines import make_policy

    from mca_gym.controllers.mca import MCA
    from mca_gym.controllers.supervisor import SupervisorConfig

    with pytest.raises(ValueError, match="hold_direction must be a bool"):
        SupervisorConfig(hold_direction=1)
    queries = []
    original = MCA._shortest_side
    monkeypatch.setattr(MCA, "_shortest_side", lambda self, *a: queries.append(1) or original(self, *a))
    env = gym.make("MCA-LimitCycle-v0")
    counts, records = [], []
    for name in ("expert", "expert-afresh"):
        policy = make_policy(name, env)
        assert policy.config.hold_direction == (name == "expert")
        queries.clear()
        records.append(run_episode(env, policy, seed=15))
        counts.append(len(queries))
    held, afresh = records
    avoiding = sum(m != Mode.ATTRACTION for m in afresh.modes)
    assert counts == [1, avoiding]  # suite episode 15 avoids one cluster
    assert held.metrics.success and afresh.metrics.success
    first = [next(Mode(m) for m in r.modes if m != Mode.ATTRACTION) for r in records]
    assert first[0] == first[1]  # the first decision is made from the same sensed state


def test_named_report_scenarios_are_solved():
    for name in ("report-one-obstacle", "report-two-obstacles", "glc-five-obstacles"):
        env = gym.make("MCA-LimitCycle-v0", scenario=name)
        m = run_episode(env, ExpertPolicy.for_env(env)).metrics
        assert m.success and m.min_clearance > 0.1, name


def test_scores_through_sb3_evaluate_policy():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: Monitor(gym.make("MCA-LimitCycle-v0")) for _ in range(2)])
    venv.seed(0)
    mean_reward, _ = evaluate_policy(ExpertPolicy(), venv, n_eval_episodes=4)
    assert mean_reward > 5.0  # goal bonus 10 plus progress, minus time


def test_memory_that_grows_gives_the_same_actions():
    """Rows of obstacles and range returns grow as they fill; nothing remembered is lost on the way."""
    envs = gym.make_vec("MCA-LimitCycle-Dense-v0", num_envs=6)
    policy = ExpertPolicy.for_env(envs)
    obs, _ = envs.reset(seed=8)
    roomy = ExpertState(MCAMemory(6), np.zeros(6, dtype=bool))
    tight = ExpertState(MCAMemory(6, obstacles=1, points=1), np.zeros(6, dtype=bool))
    starts = np.ones(6, dtype=bool)
    for _ in range(300):
        actions, roomy = policy.predict(obs, roomy, starts)
        again, tight = policy.predict(obs, tight, starts)
        np.testing.assert_array_equal(actions, again)
        np.testing.assert_array_equal(roomy.modes, tight.modes)
        obs, _, terminated, truncated, _ = envs.step(actions)
        starts = terminated | truncated
    assert tight.memory.obstacles.shape[1] > 1 and tight.memory.points.shape[1] > 1
    assert tight.memory.n_points.max() > 32  # walls were remembered, beyond one step's beams


def test_memory_clear_starts_new_episodes_in_the_given_rows_only():
    memory = MCAMemory(3)
    memory.arrays.count[:] = 2
    memory.arrays.active[:] = 1
    memory.arrays.best_distance[:] = 4.0
    memory.clear(np.array([False, True, False]))
    assert memory.count.tolist() == [2, 0, 2] and memory.active.tolist() == [1, -1, 1]
    assert memory.best_distance.tolist() == [4.0, np.inf, 4.0] and len(memory) == 3


def test_expert_margin_runs_its_limit_cycles_with_the_margin_it_is_named_with():
    from mca_gym.baselines import is_policy, make_policy

    lone = gym.make("MCA-LimitCycle-v0", scenario="report-one-obstacle")
    close, expert = make_policy("expert-margin:0.15", lone), make_policy("expert", lone)
    assert close.config.limit_cycle.safety_margin == 0.15 and expert.config.limit_cycle.safety_margin == 0.2
    a, b = (run_episode(lone, policy).metrics for policy in (expert, close))
    # the same one avoidance (two switches), on a circle 0.05 m nearer the obstacle: a nearer pass, a shorter path
    assert a.success and b.success and a.switches == b.switches == 2
    assert 0.0 < b.min_clearance < a.min_clearance - 0.03 and b.path_length < a.path_length
    assert is_policy("expert-margin:0") and is_policy("expert-margin:0.175")
    for bad in ("expert-margin", "expert-margin:", "expert-margin:-0.1", "expert-margin:nan", "expert-margin:wide"):
        assert not is_policy(bad)
    with pytest.raises(ValueError, match="safety margin must be a number of metres >= 0"):
        make_policy("expert-margin:-0.1", lone)


def test_stuck_time_none_switches_rule_8_off():
    """``stuck_time=None`` never flips for lack of progress: it drives as a timer that never runs out.

    Trap map 1 (the ``traps`` stress family): the straight line to the goal ends in a cup. With the
    rule (10 s), the expert stalls inside, flips and goes back round; without it, it follows the cup's
    wall out on the side it chose and arrives on a path 10 m shorter.
    """
    from mca_gym.benchmarks.stress import set_kwargs

    from mca_gym.controllers.supervisor import SupervisorConfig

    trap = gym.make("MCA-LimitCycle-v0", **set_kwargs("traps"))
    runs = {
        t: run_episode(trap, ExpertPolicy.for_env(trap, config=SupervisorConfig(stuck_time=t)), seed=1)
        for t in (10.0, None, 1e6)
    }
    np.testing.assert_array_equal(runs[None].trajectory, runs[1e6].trajectory)
    flipped, patient = runs[10.0].metrics, runs[None].metrics
    assert flipped.success and patient.success and patient.path_length < flipped.path_length - 8.0
    assert ExpertPolicy(config=SupervisorConfig(stuck_time=None)).mca.rules.stuck_time == np.inf
    with pytest.raises(ValueError, match="stuck_time"):
        SupervisorConfig(stuck_time=0.0)


def test_every_expert_variant_takes_a_margin():
    """``NAME-margin:M`` is the variant NAME (its SupervisorConfig or LimitCycleConfig fields) at margin M [m]."""
    from mca_gym.baselines import EXPERT_VARIANTS, LIMIT_CYCLE_FIELDS, is_policy, make_policy

    from train.imitation import WarmStart, is_teacher

    lone = gym.make("MCA-LimitCycle-v0", scenario="report-one-obstacle")
    for name, fields in EXPERT_VARIANTS.items():
        plain, close = make_policy(name, lone), make_policy(f"{name}-margin:0.15", lone)
        assert plain.config.limit_cycle.safety_margin == 0.2 and close.config.limit_cycle.safety_margin == 0.15
        for policy in (plain, close):
            for field, value in fields.items():
                owner = policy.config.limit_cycle if field in LIMIT_CYCLE_FIELDS else policy.config
                assert getattr(owner, field) == value
        assert is_teacher(name) and is_teacher(f"{name}-margin:0.15") and not is_policy(f"{name}-margin:-1")
    assert make_policy("expert-no-stuck-flip-margin:0.175", lone).config.stuck_time is None
    wide = make_policy("expert-wide-influence-margin:0.175", lone).config.limit_cycle
    assert (wide.safety_margin, wide.influence_margin) == (0.175, 0.4)
    assert WarmStart(steps=10, teacher="expert-no-stuck-flip-margin:0.175").teacher.endswith("0.175")
    with pytest.raises(ValueError, match="NAME-margin:M for the variant NAME"):
        WarmStart(steps=10, teacher="expert-pid-margin:0.15")
