"""Training's Adam: torch's multi-tensor implementation, and its step in fewer Python calls.

Every ``torch.optim.Adam`` in training (PPO's, the warm start's fit) takes :data:`ADAM_KWARGS`;
:func:`adam_step` takes its steps where the optimizer is a plain one (:func:`_lean`) and
falls back to torch's ``step`` everywhere else.
"""

from __future__ import annotations

from typing import Any

import torch
from torch.optim import optimizer as torch_optimizer

ADAM_KWARGS: dict[str, Any] = {"foreach": True}
"""Keyword arguments of every ``torch.optim.Adam`` in training (PPO's and the warm start's fit).

torch's multi-tensor implementation: on CPU it does the default for-loop's arithmetic, element for
element and in the same order, so the weights are the same to the bit (a test holds the two
together), in fewer Python calls per step. (The fused kernel is faster still but rounds differently.)
"""


_ONE = torch.tensor(1.0)
"""The step counters' increment, as torch's Adam adds it to CPU steps (one tensor, made once)."""


def _lean(optimizer: torch.optim.Optimizer, params: list[torch.Tensor]) -> bool:
    """Whether :func:`adam_step` may take ``optimizer``'s step itself (else torch's ``step`` does).

    That is: a ``torch.optim.Adam`` of one multi-tensor group without AMSGrad, weight decay,
    ``maximize``, ``capturable``, ``fused`` or ``differentiable``, with float hyperparameters; no
    step hooks; real CPU parameters whose state exists.
    """
    if type(optimizer) is not torch.optim.Adam or len(optimizer.param_groups) != 1:
        return False
    group = optimizer.param_groups[0]
    if group["foreach"] is not True or group["weight_decay"] != 0:
        return False
    if any(group[k] for k in ("amsgrad", "maximize", "capturable", "fused", "differentiable")):
        return False
    if any(isinstance(v, torch.Tensor) for v in (group["lr"], group["eps"], *group["betas"])):
        return False
    hooks = (optimizer._optimizer_step_pre_hooks, optimizer._optimizer_step_post_hooks)
    if any(hooks) or torch_optimizer._global_optimizer_pre_hooks or torch_optimizer._global_optimizer_post_hooks:
        return False
    state = optimizer.state
    return all(p.device.type == "cpu" and not p.is_complex() and len(state[p]) > 0 for p in params)


def adam_step(optimizer: torch.optim.Optimizer) -> None:
    """``optimizer.step()``; for torch's multi-tensor (``foreach``) Adam, in fewer Python calls.

    The kernels of torch's ``_multi_tensor_adam`` on the same arguments in the same order, so the
    same bits (a test holds the two together), without the per-step checks, grouping and
    lazy-state code around them: about 150 us less Python per step of the recipes' actor, which
    on two cores runs beside the critic's half of the update. Torch's own ``step`` takes the
    first step (it makes the state) and any optimizer this does not cover (:func:`_lean`).
    """
    params = [p for group in optimizer.param_groups for p in group["params"] if p.grad is not None]
    if not _lean(optimizer, params):
        optimizer.step()
        return
    if not params:
        return
    group = optimizer.param_groups[0]
    state = optimizer.state
    grads = [p.grad for p in params]
    exp_avgs = [state[p]["exp_avg"] for p in params]
    exp_avg_sqs = [state[p]["exp_avg_sq"] for p in params]
    steps = [state[p]["step"] for p in params]
    (beta1, beta2), lr, eps = group["betas"], group["lr"], group["eps"]
    with torch.no_grad():
        torch._foreach_add_(steps, _ONE, alpha=1.0)
        torch._foreach_lerp_(exp_avgs, grads, 1 - beta1)
        torch._foreach_mul_(exp_avg_sqs, beta2)
        torch._foreach_addcmul_(exp_avg_sqs, grads, grads, 1 - beta2)
        counts = [step.item() for step in steps]
        step_size = [(lr / (1 - beta1**t)) * -1 for t in counts]
        bias_correction2_sqrt = [(1 - beta2**t) ** 0.5 for t in counts]
        denominators = torch._foreach_sqrt(exp_avg_sqs)
        torch._foreach_div_(denominators, bias_correction2_sqrt)
        torch._foreach_add_(denominators, eps)
        torch._foreach_addcdiv_(params, exp_avgs, denominators, step_size)
