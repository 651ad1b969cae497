from __future__ import annotations

import pytest
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from findrl.corpus.expert_table import ExpertTable
from findrl.evaluation import EvalResult, evaluate_policy
from findrl.modules.qnet import (
    HelQNetwork,
    HelQNetworkConfig,
    load_qnet,
    logits_as_q_values,
    save_qnet,
)
from findrl.policies import CorpusExpertPolicy, HbatnPolicy, RandomPolicy
from findrl.trainers.dagger import DaggerConfig, DaggerTrainer, corpus_examples
from findrl.trainers.dqn import BufferConfig, DqnConfig, DqnTrainer, make_actor
from findrl.trainers.dqn_compiled import cxx_compiler

from .conftest import make_env

#: The learning criterion (issue 9): success alone cannot tell a policy that learned from one
#: that spams a move, so it asks for a mean return and few senseless moves. Measured on the
#: fixtures' env (error 0.25, penalty Z = 50, 500 episodes, seed 12): HBATN return -2.4 with no
#: violation and no non-eligible move; always verify_o 0.90 success but return -85.4 (26.6%
#: violations); always request_ot -21.0 (82% non-eligible); random -39.6 (3.1% violations,
#: 38% non-eligible); the expert -27.5. The short DQN run below (cold, 1,200 episodes) gave
#: return -4.5, -3.6, -4.7 (seeds 0, 1, 2), no violation, 0.2-3.6% non-eligible.
LEARNED_RETURN_BOUND = -8.0
MAX_VIOLATIONS = 0.02
MAX_NON_ELIGIBLE = 0.10


def learning_failures(res: EvalResult) -> list[str]:
    """Why ``res`` fails the learning criterion (empty: it passes); used by every test of it."""
    failures = []
    if not res.avg_return > LEARNED_RETURN_BOUND:
        failures.append(f"mean return {res.avg_return:.2f} <= {LEARNED_RETURN_BOUND}")
    if not res.precondition_violations < MAX_VIOLATIONS:
        failures.append(f"precondition violations {res.precondition_violations:.3f}")
    if not res.non_eligible < MAX_NON_ELIGIBLE:
        failures.append(f"non-eligible moves {res.non_eligible:.3f}")
    return failures


class ConstantPolicy(TensorDictModuleBase):
    """Always the same (action, DA) pair."""

    in_keys = ["action_mask"]  # noqa: RUF012 - TensorDictModuleBase reads class attributes
    out_keys = ["action"]  # noqa: RUF012

    def __init__(self, pair: int) -> None:
        super().__init__()
        self.pair = pair

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set("action", torch.full(tensordict.batch_size, self.pair, dtype=torch.long))
        return tensordict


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


def test_output_relu_is_a_flag():
    x = torch.randn(16, 30)
    torch.manual_seed(0)
    plain = HelQNetwork(30, 19).eval()
    torch.manual_seed(0)
    relu = HelQNetwork(30, 19, HelQNetworkConfig(output_relu=True)).eval()
    assert (plain(x) < 0).any() and (relu(x) >= 0).all()
    assert torch.equal(relu(x), plain(x).clamp_min(0))
    with pytest.raises(ValueError, match=r"agent\.network\.hidden_sizes"):
        HelQNetworkConfig(hidden_sizes=(64,))


def test_checkpoint_round_trip_and_mismatch(tmp_path, pairs, study_task):
    net = HelQNetwork(30, len(pairs)).eval()
    path = save_qnet(tmp_path / "q.pt", net, pairs, study_task.name)
    back, _ = load_qnet(path, pairs, study_task.name, 30)
    x = torch.randn(8, 30)
    assert torch.equal(net(x), back.eval()(x))
    with pytest.raises(ValueError, match="task: checkpoint 'find_study', given 'kitchen'"):
        load_qnet(path, pairs, "kitchen", 30)
    with pytest.raises(ValueError, match="observation dim: checkpoint 30, given 31"):
        load_qnet(path, pairs, study_task.name, 31)
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"junk\.pt"):
        load_qnet(tmp_path / "junk.pt", pairs, study_task.name, 30)


def test_soft_q_reading_keeps_the_greedy_policy(pairs):
    net = HelQNetwork(30, len(pairs)).eval()
    x = torch.randn(64, 30)
    before = net(x)
    logits_as_q_values(net, 0.1, -5.0)
    after = net(x)
    assert torch.equal(before.argmax(-1), after.argmax(-1))
    assert torch.allclose(after, 0.1 * before - 5.0, atol=1e-5)


def test_dagger_imitates_the_expert_and_saves_every_iteration(
    tmp_path, env_factory, pairs, study_task, study_corpus
):
    table = ExpertTable.from_trials(study_corpus, study_task)
    expert = CorpusExpertPolicy(table, study_task, pairs)
    torch.manual_seed(0)
    net = HelQNetwork(30, len(pairs))
    cfg = DaggerConfig(iterations=4, episodes_per_iteration=16, warmup_iteration=3, epochs=5)
    trainer = DaggerTrainer(
        env_factory(16, 25, seed=1),
        net,
        expert,
        cfg,
        tmp_path,
        task=study_task,
        pairs=pairs,
        initial=corpus_examples(table, study_task, pairs),
    )
    warm = trainer.run()
    assert [p.name for p in trainer.checkpoints] == [f"iter_{i:02d}.pt" for i in range(1, 5)]
    assert warm.read_bytes() == (tmp_path / "dagger" / "iter_03.pt").read_bytes()
    assert (tmp_path / "dagger.csv").exists() and (tmp_path / "dagger.png").exists()
    losses = [r["warmup/loss"] for r in trainer.metrics.rows]
    assert losses[-1] < losses[0]
    # on states the env visits, the warmed-up network chooses what the expert would
    env = env_factory(256, seed=5)
    res = evaluate_policy(
        env,
        make_actor(net.eval(), len(pairs), False),
        256,
        20,
        seed=5,
        reference_policies={"expert": expert},
    )
    assert res.agreement["expert"] > 0.8


def _dqn(
    tmp_path,
    env_factory,
    pairs,
    study_task,
    episodes,
    evaluate=None,
    seed=0,
    update="fused",
    dropout_draws="exact",
    updates_per_call=1,
):
    torch.manual_seed(seed)
    net = HelQNetwork(30, len(pairs))
    cfg = DqnConfig(
        episodes=episodes,
        eval_every=300,
        log_every=100,
        eps_decay_episodes=600,
        learning_starts=500,
        update=update,
        dropout_draws=dropout_draws,
        updates_per_call=updates_per_call,
    )
    return DqnTrainer(
        env_factory(64, seed=seed),
        net,
        cfg,
        BufferConfig(size=20_000),
        tmp_path,
        task=study_task,
        pairs=pairs,
        masked=False,
        evaluate=evaluate,
        tensorboard=False,
    )


@pytest.mark.parametrize(
    ("update", "dropout_draws", "updates_per_call"),
    [
        ("fused", "exact", 1),
        ("analytic", "exact", 1),
        ("analytic", "packed", 1),
        pytest.param(
            "compiled",
            "packed",
            2,
            marks=pytest.mark.skipif(
                cxx_compiler() is None, reason="agent.dqn.update = compiled needs a C++ compiler"
            ),
        ),
    ],
)
def test_dqn_learns_past_a_threshold(
    tmp_path, env_factory, pairs, study_task, update, dropout_draws, updates_per_call
):
    """The fast updates learn (agent.dqn.update = analytic draws the same random numbers as
    fused and differs from it by float rounding, so its run is a different one; with
    dropout_draws = packed its dropout masks are other draws of Bernoulli(p); compiled is
    analytic's update as one inductor graph, the same draws, here two updates a call)."""
    eval_env = env_factory(500, seed=11)

    def evaluate(net):
        actor = make_actor(net.eval(), len(pairs), False)
        return evaluate_policy(eval_env, actor, 500, 20, seed=11, n_resamples=0).to_dict()

    trainer = _dqn(
        tmp_path,
        env_factory,
        pairs,
        study_task,
        1200,
        evaluate,
        update=update,
        dropout_draws=dropout_draws,
        updates_per_call=updates_per_call,
    )
    best = trainer.run()
    net, _ = load_qnet(best, pairs, study_task.name, 30)
    res = evaluate_policy(eval_env, make_actor(net.eval(), len(pairs), False), 500, 20, seed=12)
    assert learning_failures(res) == [], res
    for name in ("dqn.csv", "dqn.png", "final.pt", "dqn_state.pt"):
        assert (tmp_path / name).exists(), name


def test_constant_and_random_policies_fail_the_learning_criterion(env_factory, pairs, study_task):
    """The criterion the DQN must meet is one that spamming a move cannot: always verify_o,
    always request_ot and random fail it; HBATN meets it."""
    env = env_factory(500, seed=11)

    def first(action: str) -> int:
        return next(i for i, (a, _) in enumerate(pairs) if a == action)

    def measure(policy) -> EvalResult:
        return evaluate_policy(env, policy, 500, 20, seed=12, n_resamples=0)

    verify_o = measure(ConstantPolicy(first("verify_o")))
    # (on the simulator before its blind spots were closed this reached 0.90 success: the
    # simulated ELD volunteered a location after the wait a violation becomes)
    assert learning_failures(verify_o), verify_o
    assert learning_failures(measure(ConstantPolicy(first("request_ot"))))
    assert learning_failures(measure(RandomPolicy(len(pairs), seed=0)))
    assert learning_failures(measure(HbatnPolicy(study_task, pairs))) == []


def test_best_checkpoint_is_chosen_by_the_selection_score(tmp_path, env_factory, pairs, study_task):
    """Evaluations with more success but a worse score do not replace best.pt (evaluated at
    episodes 300 and 600 and at the end)."""
    evals = iter(
        [
            {"eval/success_rate": 0.80, "eval/avg_turns": 6.0, "eval/avg_return": -3.0},
            {"eval/success_rate": 0.95, "eval/avg_turns": 5.0, "eval/avg_return": -60.0},
            {"eval/success_rate": 1.00, "eval/avg_turns": 4.0, "eval/avg_return": -10.0},
        ]
    )

    def evaluate(net):
        return {**next(evals), "eval/non_eligible": 0.0}

    trainer = _dqn(tmp_path, env_factory, pairs, study_task, 600, evaluate)
    trainer.run()
    meta = torch.load(tmp_path / "best.pt", weights_only=True)
    assert meta["eval_avg_return"] == -3.0 and trainer.best == -3.0


def test_resumed_run_ends_with_the_same_policy(tmp_path, env_factory, pairs, study_task):
    full = _dqn(tmp_path / "full", env_factory, pairs, study_task, 900)
    full.run()
    part = _dqn(tmp_path / "part", env_factory, pairs, study_task, 900)
    part.run(stop_after_episodes=300)  # "interrupted" after the checkpoint at ~300 episodes
    assert part.episodes < 900
    resumed = _dqn(tmp_path / "part", env_factory, pairs, study_task, 900, seed=99)
    resumed.load_state(tmp_path / "part" / "dqn_state.pt")
    resumed.run()
    a, b = full.net.state_dict(), resumed.net.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert full.episodes == resumed.episodes and full.updates == resumed.updates


def test_seeded_dqn_runs_repeat(tmp_path, env_factory, pairs, study_task):
    a = _dqn(tmp_path / "a", env_factory, pairs, study_task, 300)
    a.run()
    b = _dqn(tmp_path / "b", env_factory, pairs, study_task, 300)
    b.run()
    sa, sb = a.net.state_dict(), b.net.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)


def test_bad_agent_config_names_the_field():
    with pytest.raises(ValueError, match=r"agent\.dqn\.gamma"):
        DqnConfig(gamma=1.5)
    with pytest.raises(ValueError, match=r"agent\.dqn\.schedule|'weekly'"):
        DqnConfig(schedule="weekly")
    with pytest.raises(ValueError, match=r"agent\.dagger\.warmup_iteration"):
        DaggerConfig(iterations=5, warmup_iteration=10)
    with pytest.raises(ValueError, match=r"buffer\.size"):
        BufferConfig(size=0)
