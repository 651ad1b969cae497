"""The fused DQN update (agent.dqn.update = fused, the default) against TorchRL's DQNLoss path
(agent.dqn.update = torchrl): for the same seed and buffer contents, the same losses and,
bit for bit, the same parameters and optimiser state after hundreds of updates."""

from __future__ import annotations

import pytest
import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.objectives import DQNLoss

from findrl.modules.qnet import HelQNetwork
from findrl.policies import RandomPolicy
from findrl.trainers.dqn import (
    BufferConfig,
    BufferSampler,
    DqnConfig,
    DqnTrainer,
    UpdateImpl,
    make_actor,
)
from findrl.trainers.dqn_update import FusedDqnUpdate

from .conftest import make_env


@pytest.fixture(scope="module")
def transitions(study_task, study_simulator, study_opening):
    """3,072 stored transitions of a random policy, with and without an action mask."""
    out = {}
    for masked in (False, True):
        env = make_env(
            study_task,
            study_simulator,
            study_opening,
            batch=64,
            mode="mask" if masked else "penalty",
            seed=3,
        )
        pairs = env.base_env.pairs
        policy, td, steps = RandomPolicy(len(pairs), masked=masked, seed=1), env.reset(), []
        for _ in range(48):
            o, td = env.step_and_maybe_reset(policy(td))
            steps.append(o.clone())
        out[masked] = (env, pairs, steps)
    return out


def _trainer(tmp_path, transitions, study_task, update, masked, *, sampler, double, size):
    env, pairs, steps = transitions[masked]
    torch.manual_seed(0)
    trainer = DqnTrainer(
        env,
        HelQNetwork(30, len(pairs)),
        DqnConfig(update=update, double_dqn=double),
        BufferConfig(size=size, sampler=sampler, batch_size=128),
        tmp_path / str(update),
        task=study_task,
        pairs=pairs,
        masked=masked,
        tensorboard=False,
    )
    for o in steps:
        trainer.rb.extend(o.select(*trainer.keys).clone())
    return trainer


def _train(trainer, n, target_every=50):
    torch.manual_seed(7)
    losses = []
    for _ in range(n):
        losses.append(trainer.update())
        if trainer.updates % target_every == 0:
            trainer.target_copy.step()
    return losses


def _assert_same(a, b):
    sa, sb = a.loss.state_dict(), b.loss.state_dict()  # online and target parameters
    assert sa.keys() == sb.keys()
    diff = {k: (sa[k] - sb[k]).abs().max().item() for k in sa if not torch.equal(sa[k], sb[k])}
    assert diff == {}, diff
    oa, ob = a.opt.state_dict()["state"], b.opt.state_dict()["state"]
    assert all(torch.equal(oa[i][k], ob[i][k]) for i in oa for k in oa[i])


@pytest.mark.parametrize(
    ("sampler", "double", "masked", "size"),
    [
        (BufferSampler.uniform, True, False, 20_000),  # the default configuration
        (BufferSampler.uniform, True, True, 20_000),  # preconditions = mask
        (BufferSampler.uniform, False, False, 20_000),  # plain DQN target
        (BufferSampler.without_replacement, True, False, 20_000),
        (BufferSampler.uniform, True, False, 2_000),  # a full FIFO buffer (wrapped around)
    ],
)
def test_fused_update_equals_torchrl_bit_for_bit(
    tmp_path, transitions, study_task, sampler, double, masked, size
):
    kw = {"sampler": sampler, "double": double, "size": size}
    ref = _trainer(tmp_path, transitions, study_task, UpdateImpl.torchrl, masked, **kw)
    fast = _trainer(tmp_path, transitions, study_task, UpdateImpl.fused, masked, **kw)
    assert ref.fused is None and fast.fused is not None
    losses_ref = _train(ref, 300)
    state_ref = torch.get_rng_state()
    losses_fast = _train(fast, 300)
    state_fast = torch.get_rng_state()
    assert losses_fast == losses_ref
    _assert_same(ref, fast)
    # the same draws from torch's stream: what runs after the updates sees the same state
    assert torch.equal(state_ref, state_fast)


def test_fused_update_continues_exactly_after_a_resume(tmp_path, transitions, study_task):
    """load_state replaces the buffer's storage and the loss module's tensors: the fused
    update reads the new ones (it caches the storage's leaves)."""
    kw = {"sampler": BufferSampler.uniform, "double": True, "size": 20_000}
    ref = _trainer(tmp_path, transitions, study_task, UpdateImpl.torchrl, False, **kw)
    _train(ref, 120)
    ref.save_state(tmp_path / "ref_state.pt")
    fast = _trainer(tmp_path / "b", transitions, study_task, UpdateImpl.fused, False, **kw)
    fast.update()  # the cache holds the old storage and parameters now
    fast.load_state(tmp_path / "ref_state.pt")
    rng = torch.get_rng_state()
    a = [ref.update() for _ in range(80)]
    torch.set_rng_state(rng)
    b = [fast.update() for _ in range(80)]
    assert a == b
    _assert_same(ref, fast)


def test_fused_update_is_the_default_and_names_bad_values():
    assert DqnConfig().update is UpdateImpl.fused
    with pytest.raises(ValueError, match=r"agent\.dqn\.update = 'jit'.*fused"):
        DqnConfig(update="jit")


def test_fused_update_refuses_a_loss_it_does_not_reproduce(transitions):
    _, pairs, _ = transitions[False]
    actor = make_actor(HelQNetwork(30, len(pairs)), len(pairs), False)
    loss = DQNLoss(actor, loss_function="l1", delay_value=True)
    loss.make_value_estimator(gamma=0.9)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10))
    assert "l1" in FusedDqnUpdate.unsupported(loss, rb)
    with pytest.raises(ValueError, match=r"agent\.dqn\.update = fused: loss function 'l1'"):
        FusedDqnUpdate(
            loss,
            actor.module[0].module.net,
            rb,
            torch.optim.Adam(loss.parameters()),
            batch_size=4,
            max_grad_norm=1.0,
            masked=False,
        )
