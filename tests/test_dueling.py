"""The Dueling DDQN's network and update against their definitions, worked out by hand.

The learning test shows that the agent learns; these show that it learns the right thing: the
dueling head subtracts each sample's own mean advantage, the target is the double-Q n-step
target with no bootstrap at the goal, the loss is the importance-weighted Huber (or squared)
error, and the new priorities are the absolute TD errors.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.worlds import make_world
from uavtl_cli.agents.networks import DuelingQNetwork
from uavtl_cli.agents.replay import Batch
from uavtl_cli.config.training import resolve_training
from uavtl_cli.training.loop import make_agent


def test_dueling_head_subtracts_each_samples_own_mean_advantage():
    torch.manual_seed(0)
    net = DuelingQNetwork(2, 4, [16, 8], octaves=2)
    obs = torch.rand(5, 2)
    with torch.no_grad():
        h = torch.relu(net.trunk(net.encode(obs)))
        v, a = net.value(h), net.advantage(h)
        q = net(obs)
    for i in range(5):  # per sample: Q_i = V_i + A_i - mean over the actions of A_i
        np.testing.assert_allclose(q[i].numpy(), (v[i] + a[i] - a[i].mean()).numpy(), atol=1e-6)
    # so the mean over actions of Q is V, and a sample's Q does not depend on the others
    np.testing.assert_allclose(q.mean(1).numpy(), v[:, 0].numpy(), atol=1e-6)
    with torch.no_grad():
        alone = net(obs[2:3])
        other = net(torch.cat([obs[2:3], torch.rand(7, 2)]))[:1]
    np.testing.assert_allclose(alone.numpy(), other.numpy(), atol=1e-6)
    # the batch mean of A would differ from the per-sample one here
    assert not torch.allclose(a.mean(1), a.mean(), atol=1e-3)


def _agent(loss: str):
    cfg = resolve_training(
        {
            "algo": "dueling",
            "batch_size": 6,
            "position_octaves": 1,
            "dueling": {"hidden": [16, 8], "loss": loss, "lr": 1e-3, "replay_size": 100},
        }
    )
    agent = make_agent(cfg, make_world(), "cpu")
    with torch.no_grad():  # a target network that differs from the online one
        for p in agent.q_target.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return agent


def _batch(rng) -> Batch:
    n = 6
    z = np.zeros(n)
    return Batch(
        idx=np.arange(n),
        obs=rng.random((n, 2)).astype(np.float32),
        action=np.array([0, 1, 2, 3, 1, 2]),
        cost=z,
        constraint=z,
        reward=rng.normal(size=n),
        next_obs=rng.random((n, 2)).astype(np.float32),
        done=np.array([0.0, 1.0, 0.0, 0.0, 1.0, 0.0]),  # rows 1 and 4 reached the goal
        discount=0.99 ** np.array([10, 3, 10, 7, 1, 10], dtype=float),
        slack=z,
        weight=np.array([1.0, 0.5, 0.25, 1.0, 0.8, 0.6]),
        discount_d=np.ones(n),
    )


@pytest.mark.parametrize("loss", ["huber", "mse"])
def test_update_uses_the_double_q_target_weighted_loss_and_td_priorities(loss):
    torch.manual_seed(1)
    agent = _agent(loss)
    b = _batch(np.random.default_rng(2))
    with torch.no_grad():
        q_next = agent.q(torch.as_tensor(b.next_obs)).double().numpy()
        q_next_target = agent.q_target(torch.as_tensor(b.next_obs)).double().numpy()
        q_now = agent.q(torch.as_tensor(b.obs)).double().numpy()
    rows = np.arange(6)
    # the online network chooses the next move, the target network values it (van Hasselt)
    chosen = q_next.argmax(1)
    assert np.any(chosen != q_next_target.argmax(1))  # the test can tell the two apart
    y = b.reward + b.discount * (1.0 - b.done) * q_next_target[rows, chosen]
    err = q_now[rows, b.action] - y
    if loss == "huber":
        per_sample = np.where(np.abs(err) < 1.0, 0.5 * err**2, np.abs(err) - 0.5)
    else:
        per_sample = err**2
    want_loss = float(np.mean(b.weight * per_sample))

    seen = {}
    agent.replay.sample = lambda *args: b
    agent.replay.update_td = lambda idx, td: seen.update(idx=idx, td=td)
    before = [p.detach().clone() for p in agent.q.parameters()]
    out = agent.learn()
    assert out["q_loss"] == pytest.approx(want_loss, rel=1e-5)
    np.testing.assert_array_equal(seen["idx"], b.idx)
    np.testing.assert_allclose(seen["td"], np.abs(err), rtol=1e-5, atol=1e-6)
    # one Adam step on the online network; the target network is left alone until its copy
    assert any(not torch.equal(p, q) for p, q in zip(agent.q.parameters(), before, strict=True))
    with torch.no_grad():
        still = agent.q_target(torch.as_tensor(b.next_obs)).double().numpy()
    np.testing.assert_array_equal(still, q_next_target)
