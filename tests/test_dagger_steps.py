"""DAgger's fixed-steps retraining (agent.dagger.steps_per_iteration), the trainers' plot flag
and DQN's evaluation of its starting network (agent.dqn.eval_at_start)."""

from __future__ import annotations

import copy

import pytest
import torch
from torch import nn

from findrl.corpus.expert_table import ExpertTable
from findrl.evaluation import evaluate_policy
from findrl.modules.qnet import HelQNetwork, logits_as_q_values
from findrl.policies import CorpusExpertPolicy
from findrl.trainers.dagger import DaggerConfig, DaggerTrainer, corpus_examples
from findrl.trainers.dqn import BufferConfig, DqnConfig, DqnTrainer, make_actor

from .conftest import make_env


@pytest.fixture
def env_factory(study_task, study_simulator, study_opening):
    def make(batch: int, max_turns: int = 20, seed: int = 0):
        return make_env(
            study_task, study_simulator, study_opening, batch=batch, max_turns=max_turns, seed=seed
        )

    return make


@pytest.fixture
def pairs(env_factory):
    return env_factory(1).base_env.pairs


def _dagger(tmp_path, env_factory, pairs, study_task, study_corpus, seed=0, **cfg):
    table = ExpertTable.from_trials(study_corpus, study_task)
    torch.manual_seed(seed)
    net = HelQNetwork(30, len(pairs))
    kw = {"iterations": 3, "episodes_per_iteration": 16, "warmup_iteration": 3} | cfg
    return DaggerTrainer(
        env_factory(16, 25, seed=1),
        net,
        CorpusExpertPolicy(table, study_task, pairs),
        DaggerConfig(**kw),
        tmp_path,
        task=study_task,
        pairs=pairs,
        initial=corpus_examples(table, study_task, pairs),
        seed=seed,
        plot=False,
    )


def _count_steps(trainer) -> list[int]:
    calls: list[int] = []
    step = trainer.opt.step

    def counted(*a, **k):
        calls.append(1)
        return step(*a, **k)

    trainer.opt.step = counted
    return calls


def test_negative_steps_per_iteration_is_named():
    with pytest.raises(ValueError, match=r"agent\.dagger\.steps_per_iteration = -1"):
        DaggerConfig(steps_per_iteration=-1)


def test_fixed_steps_per_iteration_whatever_the_aggregate(
    tmp_path, env_factory, pairs, study_task, study_corpus
):
    trainer = _dagger(
        tmp_path, env_factory, pairs, study_task, study_corpus, steps_per_iteration=40
    )
    calls = _count_steps(trainer)
    sizes, steps = [], []
    for beta in (1.0, 0.5, 0.25):
        trainer.rollout(beta)
        sizes.append(sum(t.shape[0] for t in trainer.data_act))
        before = len(calls)
        trainer.fit_aggregate()
        steps.append(len(calls) - before)
    assert sizes[0] < sizes[1] < sizes[2]  # the aggregate grows ...
    assert steps == [40, 40, 40]  # ... the work per iteration does not
    # more steps than one pass: successive permutations, every example seen
    assert sizes[0] < 40 * 64


def test_fixed_steps_dagger_imitates_and_a_seeded_run_repeats(
    tmp_path, env_factory, pairs, study_task, study_corpus
):
    nets, losses = [], []
    for run in ("a", "b"):
        trainer = _dagger(
            tmp_path / run, env_factory, pairs, study_task, study_corpus, steps_per_iteration=150
        )
        trainer.run()
        nets.append(trainer.net.state_dict())
        losses.append([r["warmup/loss"] for r in trainer.metrics.rows])
    assert all(torch.equal(nets[0][k], nets[1][k]) for k in nets[0])
    assert losses[0] == losses[1]
    assert losses[0][-1] < losses[0][0]
    # plot=False: the CSV, no figure
    assert (tmp_path / "a" / "dagger.csv").exists()
    assert not (tmp_path / "a" / "dagger.png").exists()
    # the warmed-up network chooses what the expert would on the states the env visits
    table = ExpertTable.from_trials(study_corpus, study_task)
    expert = CorpusExpertPolicy(table, study_task, pairs)

    def agreement(net: HelQNetwork) -> float:
        res = evaluate_policy(
            env_factory(256, seed=5),
            make_actor(net.eval(), len(pairs), False),
            256,
            20,
            seed=5,
            reference_policies={"expert": expert},
        )
        return res.agreement["expert"]

    torch.manual_seed(0)
    untrained = agreement(HelQNetwork(30, len(pairs)))
    net = HelQNetwork(30, len(pairs))
    net.load_state_dict(nets[0])
    warmed = agreement(net)
    # (measured: 0.66 after 3 x 150 steps; 10 epochs a pass reach about 0.8)
    assert warmed > 0.6 and warmed > untrained + 0.3, (warmed, untrained)


def test_epochs_mode_is_the_former_full_pass_loop(
    tmp_path, env_factory, pairs, study_task, study_corpus
):
    """steps_per_iteration = 0 (the default) keeps the seeded stream: the same weights as the
    loop it replaced (epochs full passes in batch_size minibatches of one permutation each)."""
    trainer = _dagger(tmp_path, env_factory, pairs, study_task, study_corpus, epochs=3)
    trainer.rollout(1.0)
    net0, opt0 = copy.deepcopy(trainer.net), None
    opt0 = torch.optim.Adam(net0.parameters(), lr=trainer.cfg.lr)
    opt0.load_state_dict(trainer.opt.state_dict())
    gen0 = torch.Generator().manual_seed(0)
    gen0.set_state(trainer.gen.get_state())
    rng = torch.get_rng_state()
    loss = trainer.fit_aggregate()

    torch.set_rng_state(rng)  # dropout's draws
    x, y = torch.cat(trainer.data_obs), torch.cat(trainer.data_act)
    n, bs = x.shape[0], trainer.cfg.batch_size
    net0.train()
    for _ in range(3):
        perm = torch.randperm(n, generator=gen0)
        total = 0.0
        for i in range(0, n, bs):
            idx = perm[i : i + bs]
            lo = nn.CrossEntropyLoss()(net0(x[idx]), y[idx])
            opt0.zero_grad()
            lo.backward()
            opt0.step()
            total += lo.item() * idx.numel()
    assert loss == total / n
    for (k, a), b in zip(trainer.net.state_dict().items(), net0.state_dict().values(), strict=True):
        assert torch.equal(a, b), k


def test_eval_at_start_evaluates_the_warm_start_before_any_update(
    tmp_path, env_factory, pairs, study_task, study_corpus
):
    dagger = _dagger(
        tmp_path / "d", env_factory, pairs, study_task, study_corpus, steps_per_iteration=60
    )
    dagger.run()
    net = logits_as_q_values(dagger.net, 0.1, -5.0)
    eval_env = env_factory(128, seed=11)
    seen = []

    def evaluate(n):
        seen.append((trainer.episodes, trainer.updates))
        actor = make_actor(n.eval(), len(pairs), False)
        return evaluate_policy(eval_env, actor, 128, 20, seed=11, n_resamples=0).to_dict()

    warm = evaluate_policy(
        eval_env, make_actor(net.eval(), len(pairs), False), 128, 20, seed=11, n_resamples=0
    )
    cfg = DqnConfig(episodes=150, eval_every=100, eval_at_start=True, learning_starts=256)
    trainer = DqnTrainer(
        env_factory(64, seed=2),
        net,
        cfg,
        BufferConfig(size=5000),
        tmp_path / "q",
        task=study_task,
        pairs=pairs,
        masked=False,
        evaluate=evaluate,
        tensorboard=False,
        plot=False,
    )
    trainer.run()
    assert seen[0] == (0, 0)  # the starting network, before any step or update
    assert len(seen) >= 3  # then every eval_every episodes and at the end
    first = trainer.metrics.rows[0]
    assert first["step"] == 0.0
    assert first["eval/success_rate"] == warm.success_rate  # the warm start itself
    assert (tmp_path / "q" / "dqn.csv").exists()
    assert not (tmp_path / "q" / "dqn.png").exists()
