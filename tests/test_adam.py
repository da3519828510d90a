"""train.adam's step against torch's Adam: the same parameters and state, to the bit."""

import pytest
import torch
from mca_gym.train import adam


def _adam_pair(seed: int, **settings):
    """Two copies of the same parameters (a missing gradient among them), each with its own Adam."""
    generator = torch.Generator().manual_seed(seed)
    shapes = [(16, 5), (16,), (2, 16), (2,), (3,)]
    first = [torch.nn.Parameter(torch.randn(s, generator=generator)) for s in shapes]
    second = [torch.nn.Parameter(p.detach().clone()) for p in first]
    options = {"lr": 3e-4, "eps": 1e-5, "foreach": True, **settings}
    return (first, torch.optim.Adam(first, **options)), (second, torch.optim.Adam(second, **options))


@pytest.mark.parametrize(
    "settings", [{}, {"betas": (0.8, 0.95)}, {"amsgrad": True}, {"weight_decay": 0.01}, {"foreach": False}]
)
def test_adam_step_is_torchs_adam_step_to_the_bit(settings):
    (torch_params, torch_adam), (lean_params, lean_adam) = _adam_pair(0, **settings)
    own_steps = []
    torch_step = lean_adam.step
    lean_adam.step = lambda: own_steps.append(1) or torch_step()  # counts the steps torch takes itself
    generator = torch.Generator().manual_seed(1)
    for step in range(12):
        lr = 3e-4 * (1 - step / 11) - 1e-6  # down to below 0, as SB3's last update of a linear schedule
        for optimizer in (torch_adam, lean_adam):
            optimizer.param_groups[0]["lr"] = lr
        for p, q in zip(torch_params, lean_params, strict=True):
            gradient = None if (step % 4 == 3 and p.shape == (3,)) else torch.randn(p.shape, generator=generator)
            p.grad = q.grad = gradient if gradient is None else gradient.clone()
        torch_adam.step()
        adam.adam_step(lean_adam)
        for p, q in zip(torch_params, lean_params, strict=True):
            assert torch.equal(p, q)
            for name in torch_adam.state[p]:
                assert torch.equal(torch_adam.state[p][name], lean_adam.state[q][name]), name
    plain = settings in ({}, {"betas": (0.8, 0.95)})
    assert len(own_steps) == (1 if plain else 12)  # plain: torch's only for the first step, which makes the state


def test_adam_step_with_an_optimizer_hook_is_torchs_own():
    (_, torch_adam), (lean_params, lean_adam) = _adam_pair(0)
    calls = []
    lean_adam.register_step_post_hook(lambda *_: calls.append(1))
    for p in lean_params:
        p.grad = torch.ones_like(p)
    adam.adam_step(lean_adam)
    adam.adam_step(lean_adam)
    assert calls == [1, 1]


def test_adam_step_of_another_optimizer_is_its_own_step():
    params = [torch.nn.Parameter(torch.ones(3))]
    sgd = torch.optim.SGD(params, lr=0.5)
    params[0].grad = torch.ones(3)
    adam.adam_step(sgd)
    assert torch.equal(params[0].detach(), torch.full((3,), 0.5))
