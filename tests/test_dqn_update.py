"""The fused DQN update (agent.dqn.update = fused, the default) against TorchRL's DQNLoss path
(agent.dqn.update = torchrl): for the same seed and buffer contents, the same losses and,
bit for bit, the same parameters and optimiser state after hundreds of updates. The analytic
update (agent.dqn.update = analytic) against the fused one: autograd's gradients, the same
random draws, and parameters equal up to float rounding."""

from __future__ import annotations

import pytest
import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.objectives import DQNLoss

from findrl.config import compose, group
from findrl.modules.qnet import HelQNetwork, HelQNetworkConfig
from findrl.trainers.dqn import (
    BufferConfig,
    BufferSampler,
    DqnConfig,
    DqnTrainer,
    UpdateImpl,
    make_actor,
)
from findrl.trainers.dqn_analytic import AnalyticDqnUpdate, DropoutDraws, packed_threshold
from findrl.trainers.dqn_update import FusedDqnUpdate


def filled_trainer(
    tmp_path, transitions, study_task, dqn, *, masked=False, name="run", net_cfg=None, **buffer
):
    """A DqnTrainer (seed 0) whose replay buffer holds the ``transitions`` fixture's steps
    (``masked``: the action-masked env's); ``buffer``: BufferConfig fields over size 20,000
    and batch 128."""
    env, pairs, steps = transitions[masked]
    torch.manual_seed(0)
    trainer = DqnTrainer(
        env,
        HelQNetwork(30, len(pairs), net_cfg),
        dqn,
        BufferConfig(**{"size": 20_000, "batch_size": 128, **buffer}),
        tmp_path / name,
        task=study_task,
        pairs=pairs,
        masked=masked,
        tensorboard=False,
    )
    for o in steps:
        trainer.rb.extend(o.select(*trainer.keys).clone())
    return trainer


def _trainer(tmp_path, transitions, study_task, update, masked, *, sampler, double, size):
    dqn = DqnConfig(update=update, double_dqn=double)
    return filled_trainer(
        tmp_path,
        transitions,
        study_task,
        dqn,
        masked=masked,
        name=str(update),
        size=size,
        sampler=sampler,
    )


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


# -- agent.dqn.update = analytic -------------------------------------------------------------


def _grads_of(update, seed):
    """The unclipped gradients of one update's loss from torch seed ``seed`` (the parameters
    are not stepped), the loss, and torch's RNG state after it."""
    torch.manual_seed(seed)
    loss = update.backward()
    if isinstance(update, AnalyticDqnUpdate):
        grads = [g.clone() for g in update.grads]
    else:
        grads = [p.grad.clone() for p in update.params]
    return grads, loss.item(), torch.get_rng_state()


@pytest.mark.parametrize(
    ("double", "masked", "dropout", "output_relu"),
    [
        (True, False, "train", False),  # the default configuration
        (True, True, "train", False),  # preconditions = mask
        (False, False, "train", False),  # plain DQN target
        (False, True, "train", False),
        (True, False, "eval", False),  # dropout off (the network in eval mode)
        (False, True, "eval", False),
        (True, False, "p=0", False),  # dropout 0 in train mode
        (True, True, "train", True),  # the paper's ReLU after the output layer
    ],
)
def test_analytic_gradients_equal_autograds(
    tmp_path, transitions, study_task, double, masked, dropout, output_relu
):
    """On the same parameters and the same random draws (minibatch, dropout masks), the
    hand-written backward pass gives autograd's gradients (the fused path's ``backward``),
    on random batches and after the parameters have moved."""
    cfg = HelQNetworkConfig(dropout=0.0 if dropout == "p=0" else 0.1, output_relu=output_relu)
    dqn = DqnConfig(update=UpdateImpl.analytic, double_dqn=double)
    trainer = filled_trainer(
        tmp_path, transitions, study_task, dqn, masked=masked, name="", net_cfg=cfg
    )
    analytic = trainer.fused
    assert isinstance(analytic, AnalyticDqnUpdate)
    # autograd's gradients on the very same parameters, buffer and optimiser
    reference = FusedDqnUpdate(
        trainer.loss,
        trainer.net.net,
        trainer.rb,
        trainer.opt,
        batch_size=128,
        max_grad_norm=10.0,
        masked=masked,
    )
    trainer.net.train(dropout != "eval")
    for seed in range(6):
        ga, la, rng_a = _grads_of(analytic, seed)
        gr, lr, rng_r = _grads_of(reference, seed)
        assert torch.equal(rng_a, rng_r)  # the same draws from torch's stream
        assert la == pytest.approx(lr, rel=1e-5)
        assert any(g.abs().sum() > 0 for g in gr)
        for a, r in zip(ga, gr, strict=True):
            torch.testing.assert_close(a, r, rtol=1e-4, atol=1e-6)
        for _ in range(40):  # move the parameters (and the target network) on
            trainer.update()
        trainer.target_copy.step()


@pytest.mark.parametrize(
    ("sampler", "double", "masked", "size"),
    [
        (BufferSampler.uniform, True, False, 20_000),
        (BufferSampler.uniform, True, True, 20_000),
        (BufferSampler.uniform, False, False, 20_000),
        (BufferSampler.without_replacement, True, False, 20_000),
        # 2,000 stored: every pass without replacement ends with a batch of 80
        (BufferSampler.without_replacement, True, True, 2_000),
    ],
)
def test_analytic_update_tracks_the_fused_one(
    tmp_path, transitions, study_task, sampler, double, masked, size
):
    """From the same seed and buffer, 300 analytic updates (target copy every 50) end close
    to the fused path's parameters, with close losses and the same draws from torch's stream:
    they differ by float rounding only."""
    kw = {"sampler": sampler, "double": double, "size": size}
    ref = _trainer(tmp_path, transitions, study_task, UpdateImpl.fused, masked, **kw)
    new = _trainer(tmp_path, transitions, study_task, UpdateImpl.analytic, masked, **kw)
    assert isinstance(new.fused, AnalyticDqnUpdate)
    assert len(new.rb) == min(size, 3072)
    losses_ref = _train(ref, 300)
    state_ref = torch.get_rng_state()
    losses_new = _train(new, 300)
    assert torch.equal(state_ref, torch.get_rng_state())
    assert losses_new == pytest.approx(losses_ref, rel=1e-4, abs=1e-5)
    sa, sb = ref.loss.state_dict(), new.loss.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        torch.testing.assert_close(sb[k], sa[k], rtol=1e-4, atol=1e-5, msg=k)
    oa, ob = ref.opt.state_dict()["state"], new.opt.state_dict()["state"]
    for i in oa:
        assert oa[i]["step"].item() == ob[i]["step"].item() == 300
        torch.testing.assert_close(ob[i]["exp_avg"], oa[i]["exp_avg"], rtol=1e-4, atol=1e-6)


def test_analytic_update_continues_after_a_resume(tmp_path, transitions, study_task):
    """A resume replaces the storage and the optimiser's state: the analytic update reads
    the new ones, and from the same checkpoint tracks the fused path."""
    kw = {"sampler": BufferSampler.uniform, "double": True, "size": 20_000}
    ref = _trainer(tmp_path, transitions, study_task, UpdateImpl.fused, False, **kw)
    _train(ref, 120)
    ref.save_state(tmp_path / "ref_state.pt")
    new = _trainer(tmp_path / "b", transitions, study_task, UpdateImpl.analytic, False, **kw)
    new.update()  # its caches hold the old storage and optimiser state now
    new.load_state(tmp_path / "ref_state.pt")
    rng = torch.get_rng_state()
    a = [ref.update() for _ in range(80)]
    torch.set_rng_state(rng)
    b = [new.update() for _ in range(80)]
    assert b == pytest.approx(a, rel=1e-4, abs=1e-5)
    assert new.opt.state_dict()["state"][0]["step"].item() == 200
    sa, sb = ref.loss.state_dict(), new.loss.state_dict()
    for k in sa:
        torch.testing.assert_close(sb[k], sa[k], rtol=1e-4, atol=1e-5, msg=k)


def test_analytic_update_is_a_choice_not_the_default():
    assert DqnConfig(update="analytic").update is UpdateImpl.analytic
    assert DqnConfig().update is UpdateImpl.fused
    with pytest.raises(ValueError, match=r"agent\.dqn\.update = 'jit'.*analytic"):
        DqnConfig(update="jit")
    # the config schema: a choice at compose time, an unknown value refused there
    cfg = compose(["agent.dqn.update=analytic"])
    assert group(cfg, "agent").dqn.update is UpdateImpl.analytic
    assert group(compose(), "agent").dqn.update is UpdateImpl.fused
    with pytest.raises(Exception, match=r"agent\.dqn\.update=jit") as e:
        compose(["agent.dqn.update=jit"])
    assert "analytic" in str(e.value.__cause__), e.value.__cause__  # the allowed values


def test_analytic_update_refuses_what_it_does_not_reproduce(transitions):
    _, pairs, _ = transitions[False]
    net = HelQNetwork(30, len(pairs))
    actor = make_actor(net, len(pairs), False)
    kw = {"batch_size": 4, "max_grad_norm": 1.0, "masked": False}
    loss = DQNLoss(actor, loss_function="l1", delay_value=True)
    loss.make_value_estimator(gamma=0.9)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10))
    adam = torch.optim.Adam(loss.parameters(), fused=True)
    with pytest.raises(ValueError, match=r"agent\.dqn\.update = analytic: loss function 'l1'"):
        AnalyticDqnUpdate(loss, net.net, rb, adam, **kw)
    loss = DQNLoss(actor, loss_function="l2", delay_value=True)
    loss.make_value_estimator(gamma=0.9)
    for opt, why in [
        (torch.optim.Adam(loss.parameters()), "fused=True"),
        (torch.optim.SGD(loss.parameters(), lr=0.1), "SGD"),
        (torch.optim.Adam(loss.parameters(), fused=True, amsgrad=True), "amsgrad"),
    ]:
        with pytest.raises(ValueError, match=rf"agent\.dqn\.update = analytic: .*{why}"):
            AnalyticDqnUpdate(loss, net.net, rb, opt, **kw)
    # a layer without a hand-written backward pass
    net.net[1] = torch.nn.Tanh()
    loss = DQNLoss(make_actor(net, len(pairs), False), loss_function="l2", delay_value=True)
    loss.make_value_estimator(gamma=0.9)
    with pytest.raises(ValueError, match=r"agent\.dqn\.update = analytic: .*Tanh.*fused"):
        AnalyticDqnUpdate(loss, net.net, rb, torch.optim.Adam(loss.parameters(), fused=True), **kw)


# -- agent.dqn.dropout_draws = packed ----------------------------------------------------------


def _packed(tmp_path, transitions, study_task, masked=False, double=True, draws="packed"):
    dqn = DqnConfig(update=UpdateImpl.analytic, dropout_draws=draws, double_dqn=double)
    name = f"{draws}-{masked}-{double}"
    trainer = filled_trainer(tmp_path, transitions, study_task, dqn, masked=masked, name=name)
    trainer.net.train()
    return trainer


def test_packed_threshold_quantises_p_to_16_bits():
    assert packed_threshold(0.0) == -32768  # every int16 chunk >= it: nothing dropped
    assert packed_threshold(0.1) == 6554 - 32768  # dropped: 6554 / 65536 = 0.1000061
    assert packed_threshold(0.5) == 0
    assert abs((packed_threshold(0.1) + 32768) / 65536 - 0.1) <= 2**-17
    with pytest.raises(ValueError, match=r"dropout_draws = packed: dropout p = 0\.999999"):
        packed_threshold(0.999999)
    with pytest.raises(ValueError, match=r"dropout p = 1\.0"):
        packed_threshold(1.0)


def test_packed_masks_are_bernoulli_p(tmp_path, transitions, study_task):
    """400 updates' masks (400 x 384 x 64 entries): the drop rate is p (to its 2^-16
    quantisation) overall and at each of the four 16-bit chunks of a word (the top chunk
    included: the words are drawn over the full 64 bits, not random_()'s [0, 2^63)),
    neighbouring entries are uncorrelated, and a kept entry is 1/(1-p) as bernoulli_'s."""
    trainer = _packed(tmp_path, transitions, study_task)
    update = trainer.fused
    plan = update._plan(128)
    (mask,) = plan.masks.values()
    assert mask.shape == (3 * 128, 64)  # online on obs and next obs, target on next obs
    torch.manual_seed(5)
    kept, signs = [], []
    for _ in range(400):
        update.backward()
        kept.append(mask.flatten() != 0)
        signs.append((plan.words < 0).float().mean())
        assert torch.equal(mask[mask != 0], torch.full_like(mask[mask != 0], 1.0).div_(0.9))
    k = torch.stack(kept).double()  # (400, 24576)
    p = 6554 / 65536
    n = k.numel()
    sd = (p * (1 - p) / n) ** 0.5
    assert abs(1 - k.mean().item() - p) < 5 * sd, k.mean()
    for pos in range(4):  # the chunk's place in its 64-bit word
        rate = 1 - k[:, pos::4].mean().item()
        assert abs(rate - p) < 5 * sd * 2, (pos, rate)
    assert abs(torch.stack(signs).mean().item() - 0.5) < 0.01  # words' top bits are random
    x = k - k.mean()
    for lag in (1, 2, 3, 4, 64):  # within a word, across words, across rows
        corr = (x[:, :-lag] * x[:, lag:]).mean() / x.var()
        assert abs(corr.item()) < 5 / (n**0.5), (lag, corr)
    # consecutive updates' masks are not the same draws
    corr = (x[:-1] * x[1:]).mean() / x.var()
    assert abs(corr.item()) < 5 / (n**0.5)


def test_packed_draws_one_random_word_per_four_entries(tmp_path, transitions, study_task):
    """What packed takes from torch's stream: the minibatch (torch.randint, as RandomSampler
    draws it), then one random_ of 384 x 64 / 4 words over the full int64 range; nothing else."""
    update = _packed(tmp_path, transitions, study_task).fused
    torch.manual_seed(3)
    idx = torch.randint(0, len(update.rb), (128,))
    torch.empty(3 * 128 * 64 // 4, dtype=torch.int64).random_(-(2**63), None)
    expected = torch.get_rng_state()
    torch.manual_seed(3)
    update.backward()
    assert torch.equal(torch.get_rng_state(), expected)
    assert torch.equal(update._idx, idx)  # the minibatch the buffer's sampler would draw
    torch.manual_seed(3)
    sampled, _ = update.rb.sampler.sample(update.rb.storage, 128)
    assert torch.equal(sampled, idx)


@pytest.mark.parametrize(("double", "masked"), [(True, False), (True, True), (False, False)])
def test_packed_gradients_equal_autograds_on_its_masks(
    tmp_path, transitions, study_task, double, masked
):
    """The hand-written backward pass with packed masks: autograd's gradients of the same loss
    computed with those masks (rows: online pass on the observation, on the next observation
    for double DQN, target pass on the next observation)."""
    trainer = _packed(tmp_path, transitions, study_task, masked=masked, double=double)
    update = trainer.fused
    for _ in range(30):  # move the parameters and the target network off their init
        trainer.update()
    trainer.target_copy.step()
    for _ in range(10):
        trainer.update()
    torch.manual_seed(11)
    update.backward()
    plan = update._plan(128)
    bf, (mask,) = plan.batch, plan.masks.values()
    B = 128
    R = bf.rows_online
    online = [p.detach().clone().requires_grad_() for p in update.online]
    target = [p.detach() for p in update.target]
    lowest = torch.finfo(torch.float32).min

    def q(x, ps, m):
        h = torch.relu(x @ ps[0].t() + ps[1])
        h = torch.relu(h @ ps[2].t() + ps[3]) * m
        return h @ ps[4].t() + ps[5]

    x_obs, x_next = bf.x[:B].clone(), bf.x[B:].clone()
    allowed_obs, allowed_next = bf.allowed[:B].clone(), bf.allowed[B:].clone()
    q_obs = q(x_obs, online, mask[:B])
    q_tgt = q(x_next, target, mask[R:])
    if masked:
        q_obs = torch.where(allowed_obs, q_obs, lowest)
        q_tgt = torch.where(allowed_next, q_tgt, lowest)
    pred = q_obs.gather(1, bf.action.unsqueeze(1))
    with torch.no_grad():
        if double:
            q_next = q(x_next, online, mask[B:R])
            if masked:
                q_next = torch.where(allowed_next, q_next, lowest)
            nv = q_tgt.gather(1, q_next.argmax(1, keepdim=True))
        else:
            nv = q_tgt.amax(1, keepdim=True)
        nv = nv.masked_fill(bf.terminated, 0.0)
        tgt = bf.reward + update.gamma * nv
    loss = ((pred - tgt) ** 2).mean()
    loss.backward()
    assert any(g.abs().sum() > 0 for g in update.grads)
    for a, p in zip(update.grads, online, strict=True):
        torch.testing.assert_close(a, p.grad, rtol=1e-4, atol=1e-6)


def test_packed_seeded_runs_repeat_and_differ_from_exact(tmp_path, transitions, study_task):
    """Same seed, same buffer: packed ends with the same parameters bit for bit; it is a
    different stream from exact's (other random numbers), so those differ."""
    runs = {}
    for name, draws in (("a", "packed"), ("b", "packed"), ("exact", "exact")):
        trainer = _packed(tmp_path / name, transitions, study_task, draws=draws)
        _train(trainer, 150)
        runs[name] = trainer
    _assert_same(runs["a"], runs["b"])
    sa, se = runs["a"].loss.state_dict(), runs["exact"].loss.state_dict()
    assert any(not torch.equal(sa[k], se[k]) for k in sa)


def test_dropout_draws_is_checked_at_compose_time():
    assert DqnConfig().dropout_draws is DropoutDraws.exact
    assert DqnConfig(update="analytic", dropout_draws="packed").dropout_draws is (
        DropoutDraws.packed
    )
    with pytest.raises(ValueError, match=r"agent\.dqn\.dropout_draws = 'fast'.*exact.*packed"):
        DqnConfig(update="analytic", dropout_draws="fast")
    for update in ("fused", "torchrl"):
        needs = rf"dropout_draws = packed: needs agent\.dqn\.update = analytic.*{update}"
        with pytest.raises(ValueError, match=needs):
            DqnConfig(update=update, dropout_draws="packed")
    cfg = compose(["agent.dqn.update=analytic", "agent.dqn.dropout_draws=packed"])
    assert group(cfg, "agent").dqn.dropout_draws is DropoutDraws.packed
    with pytest.raises(Exception, match=r"agent\.dqn\.dropout_draws=fast") as e:
        compose(["agent.dqn.dropout_draws=fast"])
    assert "exact" in str(e.value.__cause__) and "packed" in str(e.value.__cause__)
    with pytest.raises(ValueError, match=r"needs agent\.dqn\.update = analytic"):
        group(compose(["agent.dqn.dropout_draws=packed"]), "agent")
