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
from findrl.policies import RandomPolicy
from findrl.trainers.dqn import BufferConfig, BufferSampler, DqnConfig, DqnTrainer, UpdateImpl
from findrl.trainers.dqn_compiled import CompiledDqnUpdate, cxx_compiler

from .conftest import make_env
from .test_dqn_update import _assert_same, _train

needs_cxx = pytest.mark.skipif(
    cxx_compiler() is None, reason="inductor's CPU backend needs a C++ compiler (g++)"
)


@pytest.fixture(scope="module")
def transitions(study_task, study_simulator, study_opening):
    """3,072 stored transitions of a random policy, with and without an action mask (as
    tests/test_dqn_update.py's)."""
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


def _make(tmp_path, transitions, study_task, update, *, draws="packed", masked=False, **buf):
    env, pairs, steps = transitions[masked]
    torch.manual_seed(0)
    trainer = DqnTrainer(
        env,
        HelQNetwork(30, len(pairs)),
        DqnConfig(update=update, dropout_draws=draws),
        BufferConfig(**{"size": 20_000, "batch_size": 128, **buf}),
        tmp_path / f"{update}-{draws}-{masked}",
        task=study_task,
        pairs=pairs,
        masked=masked,
        tensorboard=False,
    )
    for o in steps:
        trainer.rb.extend(o.select(*trainer.keys).clone())
    return trainer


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
