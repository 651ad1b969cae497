"""The compiled DQN update (agent.dqn.update = compiled) against the analytic one: the same
draws from torch's stream, losses and parameters equal up to float rounding, a seeded run
repeated bit for bit, a resume, and the errors. Compiling takes ~10-40 s per graph (inductor's
on-disk cache makes a repeat faster), so the graphs are few: the analytic-vs-compiled runs
share one configuration per draw mode."""

from __future__ import annotations

import pytest
import torch

from findrl.config import compose, group
from findrl.modules.qnet import HelQNetwork
from findrl.trainers.dqn import BufferConfig, BufferSampler, DqnConfig, DqnTrainer, UpdateImpl
from findrl.trainers.dqn_compiled import CompiledDqnUpdate, cxx_compiler

from .test_dqn_update import _assert_same, _train, filled_trainer

needs_cxx = pytest.mark.skipif(
    cxx_compiler() is None, reason="inductor's CPU backend needs a C++ compiler (g++)"
)


def _make(tmp_path, transitions, study_task, update, *, draws="packed", masked=False, **buf):
    dqn = DqnConfig(update=update, dropout_draws=draws)
    name = f"{update}-{draws}-{masked}"
    return filled_trainer(tmp_path, transitions, study_task, dqn, masked=masked, name=name, **buf)


def _assert_close(ref, new, n):
    sa, sb = ref.loss.state_dict(), new.loss.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        torch.testing.assert_close(sb[k], sa[k], rtol=1e-4, atol=1e-5, msg=k)
    oa, ob = ref.opt.state_dict()["state"], new.opt.state_dict()["state"]
    for i in oa:
        assert oa[i]["step"].item() == ob[i]["step"].item() == n
        torch.testing.assert_close(ob[i]["exp_avg"], oa[i]["exp_avg"], rtol=1e-4, atol=1e-6)
        torch.testing.assert_close(ob[i]["exp_avg_sq"], oa[i]["exp_avg_sq"], rtol=1e-4, atol=1e-9)


@needs_cxx
@pytest.mark.parametrize(
    ("draws", "masked", "sampler", "size"),
    [
        # the default network and buffer with packed draws
        ("packed", False, BufferSampler.uniform, 20_000),
        # exact draws, an action mask, a sampler without replacement whose passes end with
        # a batch of 80 (run eagerly, as analytic)
        ("exact", True, BufferSampler.without_replacement, 2_000),
    ],
)
def test_compiled_update_tracks_the_analytic_one(
    tmp_path, transitions, study_task, draws, masked, sampler, size
):
    """From the same seed and buffer, 300 compiled updates (target copy every 50) take from
    torch's stream what 300 analytic updates take and end at its parameters and Adam state
    up to float rounding."""
    kw = {"draws": draws, "masked": masked, "sampler": sampler, "size": size}
    ref = _make(tmp_path, transitions, study_task, UpdateImpl.analytic, **kw)
    new = _make(tmp_path, transitions, study_task, UpdateImpl.compiled, **kw)
    assert isinstance(new.fused, CompiledDqnUpdate)
    ref.net.train(), new.net.train()
    losses_ref = _train(ref, 300)
    state_ref = torch.get_rng_state()
    losses_new = _train(new, 300)
    assert torch.equal(state_ref, torch.get_rng_state())  # the same draws
    assert new.fused.compile_seconds > 0 and len(new.fused._graphs) == 1
    assert losses_new == pytest.approx(losses_ref, rel=1e-4, abs=1e-5)
    _assert_close(ref, new, 300)


@needs_cxx
def test_compiled_update_repeats_and_resumes(tmp_path, transitions, study_task):
    """Two seeded compiled runs end with the same parameters bit for bit; a compiled update
    loaded from an analytic run's checkpoint (new storage, new optimiser state) reads the new
    tensors and continues as the analytic run does; another hyperparameter compiles a new
    graph."""
    a = _make(tmp_path / "a", transitions, study_task, UpdateImpl.compiled)
    b = _make(tmp_path / "b", transitions, study_task, UpdateImpl.compiled)
    for t in (a, b):
        t.net.train()
        _train(t, 120)
    _assert_same(a, b)
    ref = _make(tmp_path / "ref", transitions, study_task, UpdateImpl.analytic)
    ref.net.train()
    _train(ref, 120)
    ref.save_state(tmp_path / "ref_state.pt")
    b.load_state(tmp_path / "ref_state.pt")  # b's fast path holds the old state now
    rng = torch.get_rng_state()
    la = [ref.update() for _ in range(80)]
    torch.set_rng_state(rng)
    lb = [b.update() for _ in range(80)]
    assert lb == pytest.approx(la, rel=1e-4, abs=1e-5)
    _assert_close(ref, b, 200)
    # a learning rate change is a new constant of the graph: compiled again, then used
    for t in (ref, b):
        t.opt.param_groups[0]["lr"] = 5e-4
    rng = torch.get_rng_state()
    la = [ref.update() for _ in range(20)]
    torch.set_rng_state(rng)
    lb = [b.update() for _ in range(20)]
    assert len(b.fused._graphs) == 2
    assert lb == pytest.approx(la, rel=1e-4, abs=1e-5)
    _assert_close(ref, b, 220)


def test_compiled_update_is_a_choice_with_clear_errors(
    tmp_path, transitions, study_task, monkeypatch
):
    assert DqnConfig().update is UpdateImpl.fused  # the default is unchanged
    assert DqnConfig(update="compiled", dropout_draws="packed").update is UpdateImpl.compiled
    assert group(compose(["agent.dqn.update=compiled"]), "agent").dqn.update is (
        UpdateImpl.compiled
    )
    with pytest.raises(Exception, match=r"agent\.dqn\.update=jit") as e:
        compose(["agent.dqn.update=jit"])
    assert "compiled" in str(e.value.__cause__)
    # no C++ compiler: the error names the option and what is needed
    monkeypatch.setenv("CXX", "/nonexistent/g++")
    assert cxx_compiler() is None
    with pytest.raises(RuntimeError, match=r"agent\.dqn\.update = compiled: .*C\+\+ compiler"):
        _make(tmp_path, transitions, study_task, UpdateImpl.compiled)
    monkeypatch.delenv("CXX")
    if cxx_compiler() is None:
        return
    # the analytic update's checks, named as compiled
    env, pairs, _ = transitions[False]
    net = HelQNetwork(30, len(pairs))
    net.net[1] = torch.nn.Tanh()
    with pytest.raises(ValueError, match=r"agent\.dqn\.update = compiled: .*Tanh"):
        DqnTrainer(
            env,
            net,
            DqnConfig(update="compiled"),
            BufferConfig(size=1000),
            tmp_path / "tanh",
            task=study_task,
            pairs=pairs,
            masked=False,
            tensorboard=False,
        )


# -- agent.dqn.updates_per_call ----------------------------------------------------------------


def _blocks(tmp_path, transitions, study_task, k, sampler="uniform"):
    dqn = DqnConfig(
        update="compiled", dropout_draws="packed", updates_per_call=k, target_update_interval=200
    )
    trainer = filled_trainer(tmp_path, transitions, study_task, dqn, name=f"k{k}", sampler=sampler)
    trainer.net.train()
    return trainer


@needs_cxx
@pytest.mark.slow  # ~26 s: the block's graph is four updates long
def test_a_block_of_updates_is_those_updates(tmp_path, transitions, study_task):
    """updates_per_call = 4: each call draws four minibatches and dropout draws in the order
    four single updates draw them and runs the four updates in one graph: the same stream,
    and the same losses, parameters and Adam state up to float rounding (bit for bit here,
    as measured; asserted to 1e-5), a target copy between blocks included."""
    runs, states = {}, {}
    for k in (1, 4):
        t = runs[k] = _blocks(tmp_path, transitions, study_task, k)
        torch.manual_seed(4)
        losses = [x for _ in range(160 // k) for x in t.learn()]
        states[k] = torch.get_rng_state()
        t.target_copy.step()
        losses += [x for _ in range(40 // k) for x in t.learn()]
        runs[k] = (t, losses)
    (one, l1), (four, l4) = runs[1], runs[4]
    assert torch.equal(states[1], states[4])  # the same draws
    assert one.updates == four.updates == len(l4) == 200
    assert l4 == pytest.approx(l1, rel=1e-5, abs=1e-6)
    sa, sb = one.loss.state_dict(), four.loss.state_dict()
    for key in sa:
        torch.testing.assert_close(sb[key], sa[key], rtol=1e-5, atol=1e-6, msg=key)
    assert four.opt.state_dict()["state"][0]["step"].item() == 200
    assert {key[-1] for key in four.fused._graphs} == {4}  # only the block's graph


def test_updates_per_call_is_checked_at_construction(tmp_path, transitions, study_task):
    assert DqnConfig().updates_per_call == 1
    with pytest.raises(ValueError, match=r"agent\.dqn\.updates_per_call = 0: expected"):
        DqnConfig(updates_per_call=0)
    with pytest.raises(ValueError, match=r"updates_per_call = 2: needs agent\.dqn\.update = "):
        DqnConfig(update="analytic", updates_per_call=2)
    # the defaults (4 updates a step, a target copy every 250 updates) take 2, not 4
    assert DqnConfig(update="compiled", updates_per_call=2).updates_per_call == 2
    with pytest.raises(ValueError, match=r"must divide agent\.dqn\.target_update_interval = 250"):
        DqnConfig(update="compiled", updates_per_call=4)
    with pytest.raises(ValueError, match=r"must divide agent\.dqn\.updates_per_step = 4"):
        DqnConfig(update="compiled", updates_per_call=3, target_update_interval=300)
    with pytest.raises(ValueError, match=r"must divide agent\.dqn\.updates_per_optimisation"):
        DqnConfig(update="compiled", updates_per_call=3, schedule="paper")
    cfg = compose(["agent.dqn.update=compiled", "agent.dqn.updates_per_call=2"])
    assert group(cfg, "agent").dqn.updates_per_call == 2
    if cxx_compiler() is not None:
        with pytest.raises(ValueError, match=r"needs buffer\.sampler = uniform"):
            _blocks(tmp_path, transitions, study_task, 2, sampler="without_replacement")


def test_blocks_of_updates_are_checked_at_compose_time():
    from findrl.cli.entry import ConfigError, validate_config

    with pytest.raises(ValueError, match=r"agent\.dqn\.updates_per_call = True: expected"):
        DqnConfig(update="compiled", updates_per_call=True)
    blocks = ["agent.dqn.update=compiled", "agent.dqn.updates_per_call=2"]
    with pytest.raises(ConfigError, match=r"updates_per_call = 2: needs buffer\.sampler = uniform"):
        validate_config(compose([*blocks, "buffer.sampler=without_replacement"]))
    validate_config(compose(blocks))
