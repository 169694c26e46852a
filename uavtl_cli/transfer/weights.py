"""Weight transfer (docs/model.md, section 10): the learner starts from the teacher's weights plus
N(0, sigma^2).

The learner has the teacher's architecture, so every network the agent saves (robust: Q_C, Q_D
and the policy; dueling: Q) is copied parameter by parameter with fresh Gaussian noise, and
each target network restarts as a copy of its noisy online network.

A robust learner's policy network can also start softened: its output layer divided by a
temperature T, so pi_hat = softmax(logits / T). The argmax, and with it the greedy policy and
the jumpstart, is the teacher's; the actions drawn while training spread like a fresh
learner's, so it explores routes the teacher never flew instead of only the teacher's own
(docs/experiments/policy-temperature.md). The distillation sharpens it again as it learns.
"""

from __future__ import annotations

import torch

from uavtl_cli.agents.base import Agent
from uavtl_cli.errors import BadInputError


def check_same_architecture(teacher: Agent, learner: Agent) -> None:
    """One line naming the first mismatch: a different algorithm or layer shapes."""
    if teacher.algo != learner.algo:
        raise BadInputError(f"teacher is {teacher.algo}, learner is {learner.algo}")
    for name in learner.network_names:
        if name not in teacher.network_names:
            raise BadInputError(
                f"the learner has {name} and the teacher does not; weight transfer needs the "
                "same architecture"
            )
        t_state = getattr(teacher, name).state_dict()
        l_state = getattr(learner, name).state_dict()
        t_shapes = {k: tuple(v.shape) for k, v in t_state.items()}
        l_shapes = {k: tuple(v.shape) for k, v in l_state.items()}
        if t_shapes != l_shapes:
            raise BadInputError(
                f"teacher and learner networks differ ({name}: teacher {t_shapes}, "
                f"learner {l_shapes}); weight transfer needs the same architecture"
            )


def transfer_weights(
    teacher: Agent,
    learner: Agent,
    noise_std: float,
    generator: torch.Generator,
    policy_temperature: float = 1.0,
) -> None:
    """learner.w = teacher.w + N(0, noise_std^2) for every parameter, the policy's output layer
    then divided by ``policy_temperature``; targets re-synced."""
    check_same_architecture(teacher, learner)
    if policy_temperature != 1.0 and "policy" not in learner.network_names:
        raise BadInputError(
            f"a policy temperature needs a policy network; the {learner.algo} learner has none"
        )
    with torch.no_grad():
        for name in learner.network_names:
            src, dst = getattr(teacher, name), getattr(learner, name)
            for p_src, p_dst in zip(src.parameters(), dst.parameters(), strict=True):
                noise = torch.randn(p_src.shape, generator=generator, dtype=p_src.dtype)
                p_dst.copy_(p_src.detach().cpu() + noise_std * noise)
            if name == "policy" and policy_temperature != 1.0:
                output = [m for m in dst.modules() if isinstance(m, torch.nn.Linear)][-1]
                output.weight.div_(policy_temperature)
                output.bias.div_(policy_temperature)
            target = getattr(learner, f"{name}_target", None)
            if target is not None:
                target.load_state_dict(dst.state_dict())
