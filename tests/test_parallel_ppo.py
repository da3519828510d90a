"""ParallelCriticPPO against SB3's PPO: the same weights, optimizer state and logged losses, to the bit."""

import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from mca_gym.train import parallel_ppo  # noqa: E402
from mca_gym.train.callbacks import FrozenActor  # noqa: E402
from mca_gym.train.parallel_ppo import ParallelCriticPPO, SplitStep, split_forward, splittable  # noqa: E402
from mca_gym.train.ppo import make_vec_env, policy_of  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.logger import Logger  # noqa: E402
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor  # noqa: E402

LOGGED = ("train/loss", "train/value_loss", "train/policy_gradient_loss", "train/entropy_loss", "train/approx_kl")


class _Linear(BaseFeaturesExtractor):
    """A feature extractor with parameters (one linear layer), shared by actor and critic by default."""

    def __init__(self, observation_space, features_dim: int = 16) -> None:
        super().__init__(observation_space, features_dim)
        self.layer = torch.nn.Linear(observation_space.shape[0], features_dim)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.layer(observations)


def _trained(cls, env_id="MCA-LimitCycle-v0", steps=1024, callback=None, n_envs=4, **overrides):
    """``cls`` with train.ppo's policy (the recipe's [256, 256] networks, its Adam) on ``n_envs`` worlds of
    the batched core, 64 steps each per update in minibatches of 64; and its last logged values."""
    policy_kwargs = {"net_arch": [256, 256], "log_std_init": -0.5, **overrides.pop("policy_kwargs", {})}
    policy, policy_kwargs = policy_of({"policy": "MlpPolicy", "policy_kwargs": policy_kwargs})
    settings = {"n_steps": 64, "batch_size": 64, "n_epochs": 3, "ent_coef": 0.01, **overrides}
    venv = make_vec_env(env_id, n_envs, 0, "batched", {})
    model = cls(policy, venv, seed=3, device="cpu", policy_kwargs=policy_kwargs, **settings)
    model.set_logger(Logger(None, []))  # records, writes nothing (configure would make a folder)
    logged = {}
    recorded = model.logger.record

    def record(key, value, exclude=None):  # keeps the values of the last update
        logged[key] = value
        recorded(key, value, exclude)

    model.logger.record = record
    model.learn(steps, callback=callback)
    venv.close()
    return model, logged


def _assert_same(a, b):
    (first, logged_first), (second, logged_second) = a, b
    one, two = first.policy.state_dict(), second.policy.state_dict()
    assert one.keys() == two.keys() and all(torch.equal(one[k], two[k]) for k in one)
    state_one, state_two = (m.policy.optimizer.state_dict()["state"] for m in (first, second))
    assert state_one.keys() == state_two.keys()
    for k in state_one:
        assert all(torch.equal(state_one[k][name], state_two[k][name]) for name in state_one[k])
    assert first._n_updates == second._n_updates
    for key in LOGGED:
        assert logged_first[key] == logged_second[key], key


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])  # Box and Discrete
def test_the_weights_are_sb3_ppos_to_the_bit(env_id):
    _assert_same(_trained(PPO, env_id), _trained(ParallelCriticPPO, env_id))


def test_clipping_that_binds_and_no_entropy_term_give_sb3s_weights():
    """max_grad_norm 0.05 scales every step's gradients; ent_coef 0 is the flat recipe's."""
    _assert_same(*(_trained(cls, max_grad_norm=0.05, ent_coef=0.0) for cls in (PPO, ParallelCriticPPO)))


def test_a_linear_schedule_past_its_end_gives_sb3s_weights():
    """1,000 steps in updates of 256: SB3's last update runs at progress 1 - 1024 / 1000, so a linear
    rate (the recipes' lin_1e-4) is below 0 there; Adam's constructor would refuse it, SB3 steps."""
    runs = [
        _trained(cls, steps=1000, learning_rate=lambda progress: progress * 1e-3) for cls in (PPO, ParallelCriticPPO)
    ]
    assert runs[1][0].policy.optimizer.param_groups[0]["lr"] < 0
    _assert_same(*runs)


def test_an_optimizer_other_than_adam_steps_as_sb3s():
    overrides = {"policy_kwargs": {"optimizer_class": torch.optim.RMSprop, "optimizer_kwargs": {}}}
    parallel = _trained(ParallelCriticPPO, **overrides)
    assert SplitStep.of(parallel[0].policy) is None
    _assert_same(_trained(PPO, **overrides), parallel)


def test_a_clipped_value_and_an_unshared_extractor_give_sb3s_weights():
    overrides = {"clip_range_vf": 0.1, "vf_coef": 0.7, "policy_kwargs": {"share_features_extractor": False}}
    parallel = _trained(ParallelCriticPPO, **overrides)
    assert splittable(parallel[0].policy)
    _assert_same(_trained(PPO, **overrides), parallel)


def test_an_update_stopped_by_target_kl_gives_sb3s_weights():
    """A tiny target_kl stops every update after its first minibatch, before its optimizer step."""
    sb3, parallel = (_trained(cls, target_kl=1e-6, learning_rate=3e-3) for cls in (PPO, ParallelCriticPPO))
    assert parallel[0]._n_updates == 4  # one (cut) epoch per update
    _assert_same(sb3, parallel)


def test_a_frozen_actor_gives_sb3s_weights():
    """FrozenActor's critic-only warm-up (the actor's loss has no gradient), then both networks."""
    runs = [_trained(cls, steps=1536, callback=FrozenActor(768)) for cls in (PPO, ParallelCriticPPO)]
    _assert_same(*runs)
    start = _trained(PPO, steps=0)[0].policy.mlp_extractor.policy_net.state_dict()
    moved = runs[1][0].policy.mlp_extractor.policy_net.state_dict()
    assert not all(torch.equal(start[k], moved[k]) for k in start)  # the actor learned after the warm-up


def test_a_shared_extractor_with_parameters_falls_back_to_sb3s_update():
    overrides = {"policy_kwargs": {"features_extractor_class": _Linear}}
    parallel = _trained(ParallelCriticPPO, **overrides)
    assert not splittable(parallel[0].policy) and parallel[0]._critic_worker is None
    _assert_same(_trained(PPO, **overrides), parallel)


def test_the_model_saves_and_loads_as_sb3s_ppo(tmp_path):
    model, _ = _trained(ParallelCriticPPO, steps=256)
    assert model._critic_worker is not None  # the thread has run, and is not part of the file
    model.save(tmp_path / "model.zip")
    for cls in (PPO, ParallelCriticPPO):
        loaded = cls.load(tmp_path / "model.zip", device="cpu")
        saved, read = model.policy.state_dict(), loaded.policy.state_dict()
        assert all(torch.equal(saved[k], read[k]) for k in saved)
        assert loaded.num_timesteps == 256


def test_an_error_on_the_critic_thread_reaches_the_caller():
    model, _ = _trained(ParallelCriticPPO, steps=256)

    def broken(_):
        raise RuntimeError("critic failed")

    model.policy.value_net.forward = broken
    with pytest.raises(RuntimeError, match="critic failed"):
        model.train()


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_the_split_forward_pass_is_sb3s_to_the_bit(env_id):
    model, _ = _trained(ParallelCriticPPO, env_id, steps=256)
    policy, worker = model.policy, model._worker()
    obs = torch.as_tensor(make_vec_env(env_id, 8, 5, "batched", {}).reset(), dtype=torch.float32)
    for grad in (False, True):
        with torch.set_grad_enabled(grad):
            torch.manual_seed(11)
            sb3 = policy(obs)
            torch.manual_seed(11)
            split = split_forward(policy, worker, obs)
        assert all(torch.equal(a, b) for a, b in zip(sb3, split, strict=True))
        assert [t.requires_grad for t in sb3] == [t.requires_grad for t in split]
    assert "forward" not in vars(policy)  # the rollouts' split is undone after them


def test_rollouts_of_many_envs_split_the_forward_pass_and_give_sb3s_weights(monkeypatch):
    calls = []
    original = parallel_ppo.split_forward
    monkeypatch.setattr(parallel_ppo, "split_forward", lambda *a, **k: calls.append(1) or original(*a, **k))
    envs = parallel_ppo.SPLIT_ROLLOUT_ENVS
    settings = {"n_envs": envs, "n_steps": 4, "batch_size": 128, "n_epochs": 2, "steps": 2 * 4 * envs}
    _assert_same(_trained(PPO, **settings), _trained(ParallelCriticPPO, **settings))
    assert len(calls) == 2 * 4  # each rollout step of the two updates
    calls.clear()
    _trained(ParallelCriticPPO, steps=256)  # 4 envs: SB3's own pass
    assert not calls
