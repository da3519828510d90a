"""benchmarks.ppo_throughput: its --net-arch values and the model each measurement trains."""

import argparse

import pytest

pytest.importorskip("stable_baselines3")

from mca_gym.benchmarks import ppo_throughput  # noqa: E402


def test_net_arch_values():
    assert ppo_throughput._net_arch("recipe") is None
    assert ppo_throughput._net_arch("64,64") == [64, 64]
    for bad in ("64,x", "0,8", ""):
        with pytest.raises(argparse.ArgumentTypeError):
            ppo_throughput._net_arch(bad)


def test_the_command_line_defaults_to_the_recipes_layers():
    assert ppo_throughput.parse_args([]).net_arch == [None]  # argparse does not convert a list default
    assert ppo_throughput.parse_args(["--net-arch", "recipe", "64,64"]).net_arch == [None, [64, 64]]
    with pytest.raises(SystemExit):
        ppo_throughput.parse_args(["--rounds", "0"])


@pytest.mark.parametrize(("net_arch", "widths"), [(None, [256, 256]), ([8, 4], [8, 4])])
def test_the_measured_model_has_the_asked_layers_rollout_and_adam(net_arch, widths):
    model = ppo_throughput.model_for("batched", "MCA-LimitCycle-v0", 4, 256, 0, "fused", net_arch)
    for net in (model.policy.mlp_extractor.policy_net, model.policy.mlp_extractor.value_net):
        assert [layer.out_features for layer in net if hasattr(layer, "out_features")] == widths
    assert model.n_envs * model.n_steps == 256
    assert model.policy.optimizer.defaults["fused"] is True
    model.get_env().close()


def test_the_update_is_train_ppos_unless_asked():
    from mca_gym.train.parallel_ppo import ParallelCriticPPO
    from stable_baselines3 import PPO

    assert ppo_throughput.parse_args([]).update == ["parallel-critic"]
    for update, cls in (("parallel-critic", ParallelCriticPPO), ("sb3", PPO)):
        model = ppo_throughput.model_for("batched", "MCA-LimitCycle-v0", 4, 256, 0, update=update)
        assert type(model) is cls
        model.get_env().close()


def test_the_floor_times_the_recipes_passes_and_leaves_the_model_as_it_was():
    from concurrent.futures import ThreadPoolExecutor

    import torch
    from mca_gym.benchmarks import update_floor

    model = ppo_throughput.model_for("batched", "MCA-LimitCycle-v0", 4, 256, 0)
    weights = [p.detach().clone() for p in model.policy.parameters()]
    with ThreadPoolExecutor(max_workers=1) as worker:
        assert update_floor.kernels_time(model, 2, None) > 0
        assert update_floor.kernels_time(model, 2, worker) > 0
        assert ppo_throughput.product_rate(16, 2, worker) > 0
    assert all(torch.equal(p, w) for p, w in zip(model.policy.parameters(), weights, strict=True))  # no step taken
    update, rollout = update_floor.update_and_rollout(model, 2)
    assert update > 0 and rollout > 0 and model.num_timesteps == 2 * 256
    assert "train" not in vars(model) and "collect_rollouts" not in vars(model)  # the class's methods again
    from mca_gym.train.parallel_ppo import SplitStep

    step = SplitStep.step
    parts = update_floor.minibatch_parts(model, 1)
    assert sorted(parts) == sorted(update_floor.PARTS) and min(parts.values()) > 0
    assert parts["minibatch step"] > parts["actor half"] > 0
    assert SplitStep.step is step and not {"train", "_actor_half", "_critic_half"} & set(vars(model))
    model.get_env().close()
    with pytest.raises(SystemExit):
        update_floor.parse_args(["--updates", "0"])
