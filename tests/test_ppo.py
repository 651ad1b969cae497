"""PPO (findrl.trainers.ppo): learning, masking, the warm start, repeatability, resume, config."""

from __future__ import annotations

import copy
import logging
import sys

import pytest
import torch
from hydra.errors import MissingConfigException

from findrl.cli import evaluate as evaluate_entry
from findrl.cli import train
from findrl.cli.entry import ExitCode, validate_config
from findrl.config import compose
from findrl.corpus.expert_table import ExpertTable
from findrl.evaluation import evaluate_policy, selection_score
from findrl.modules.qnet import HelQNetwork, load_qnet
from findrl.policies import CorpusExpertPolicy
from findrl.trainers.dagger import DaggerConfig, DaggerTrainer, corpus_examples
from findrl.trainers.dqn import make_actor
from findrl.trainers.ppo import PpoConfig, PpoTrainer

from .conftest import make_env
from .test_agent import learning_failures
from .test_pipeline import SMALL

#: PPO's small budget in the tests: 32 envs x 20 moves a batch, 4 epochs of 5 minibatches.
#: small and fixed: these tests' thresholds were set with these values
TINY = {
    "rollout_steps": 20,
    "epochs": 4,
    "minibatch_size": 128,
    "log_every": 100,
    "lr": 3e-4,
    "warm_kl_decay_episodes": 1500,
    "warm_temperature": 1.0,
}


@pytest.fixture
def env_factory(study_task, study_simulator, study_opening):
    def make(batch: int, seed: int = 0, mode: str = "penalty"):
        return make_env(
            study_task, study_simulator, study_opening, batch=batch, seed=seed, mode=mode
        )

    return make


@pytest.fixture
def pairs(env_factory):
    return env_factory(1).base_env.pairs


def _evaluator(env_factory, pairs, masked=False, n=300, seed=11):
    env = env_factory(n, seed=seed, mode="mask" if masked else "penalty")

    def evaluate(net):
        actor = make_actor(net.eval(), len(pairs), masked)
        return evaluate_policy(env, actor, n, 20, seed=seed, n_resamples=0).to_dict()

    return evaluate


def _ppo(
    tmp_path,
    env_factory,
    pairs,
    study_task,
    episodes,
    *,
    net=None,
    evaluate=None,
    seed=0,
    masked=False,
    **overrides,
):
    torch.manual_seed(seed)
    warm = net is not None
    net = net if net is not None else HelQNetwork(30, len(pairs))
    cfg = PpoConfig(episodes=episodes, **{"eval_every": 300, **TINY, **overrides})
    return PpoTrainer(
        env_factory(32, seed=seed, mode="mask" if masked else "penalty"),
        net,
        cfg,
        tmp_path,
        task=study_task,
        pairs=pairs,
        masked=masked,
        warm_start=warm,
        evaluate=evaluate,
        tensorboard=False,
    )


@pytest.fixture(scope="module")
def dagger_net(tmp_path_factory, study_task, study_simulator, study_opening, study_corpus):
    """A short DAgger warm-up (4 iterations), as the pipeline's stage 2 gives PPO."""
    env = make_env(study_task, study_simulator, study_opening, batch=16, max_turns=25, seed=1)
    pairs = env.base_env.pairs
    table = ExpertTable.from_trials(study_corpus, study_task)
    torch.manual_seed(0)
    net = HelQNetwork(30, len(pairs))
    cfg = DaggerConfig(iterations=4, episodes_per_iteration=16, warmup_iteration=4, epochs=5)
    DaggerTrainer(
        env,
        net,
        CorpusExpertPolicy(table, study_task, pairs),
        cfg,
        tmp_path_factory.mktemp("dagger"),
        task=study_task,
        pairs=pairs,
        initial=corpus_examples(table, study_task, pairs),
    ).run()
    return net.eval()


def test_ppo_learns_past_the_learning_criterion(tmp_path, env_factory, pairs, study_task):
    """Cold PPO on a small budget meets the DQN test's criterion (return > -8, < 2%
    violations, < 10% non-eligible moves) on held-out seeded episodes; best.pt loads as a
    HEL policy checkpoint. (900 episodes were enough for the simulator an AVX-512 CPU trains;
    on AVX2 the policy still had 26% non-eligible moves there, and passed at 1,500.)"""
    trainer = _ppo(
        tmp_path,
        env_factory,
        pairs,
        study_task,
        1500,
        evaluate=_evaluator(env_factory, pairs),
        lr=1e-3,
    )
    best = trainer.run()
    net, meta = load_qnet(best, pairs, study_task.name, 30)
    assert meta["stage"] == "ppo"
    env = env_factory(500, seed=12)
    res = evaluate_policy(env, make_actor(net.eval(), len(pairs), False), 500, 20, seed=12)
    assert learning_failures(res) == [], res
    for name in ("ppo.csv", "ppo.png", "final.pt", "ppo_state.pt"):
        assert (tmp_path / name).exists(), name


def test_masked_ppo_never_draws_a_masked_pair(tmp_path, env_factory, pairs, study_task):
    """With preconditions=mask the sampling policy (MaskedCategorical) draws only allowed pairs,
    from its random start through training."""
    trainer = _ppo(tmp_path, env_factory, pairs, study_task, 200, masked=True)
    drawn = 0
    for i, batch in enumerate(trainer.collector):
        mask, action = batch.get("action_mask"), batch.get("action")
        assert mask.gather(-1, action.unsqueeze(-1)).all()
        assert not mask.all()  # the mask does forbid some pairs here
        drawn += action.numel()
        trainer.learn(batch)
        if i == 3:
            break
    assert drawn == 4 * 32 * 20


def test_warm_start_begins_as_dagger_and_stays_at_least_as_good(
    tmp_path, env_factory, pairs, study_task, dagger_net
):
    """The warm policy's greedy moves are DAgger's, and the first evaluation after PPO's
    updates (the KL penalty holding the policy near DAgger's) is not below DAgger's."""
    evaluate = _evaluator(env_factory, pairs)
    dagger = evaluate(dagger_net)
    net = copy.deepcopy(dagger_net)
    trainer = _ppo(tmp_path, env_factory, pairs, study_task, 300, net=net, evaluate=evaluate)
    trainer.run()
    evals = [r for r in trainer.metrics.rows if "eval/avg_return" in r]
    assert evals[0]["eval/avg_return"] == dagger["eval/avg_return"]  # the start is DAgger's
    assert evals[1]["step"] > 0 and trainer.updates > 0
    assert selection_score(evals[1]) >= selection_score(dagger), (evals[1], dagger)


def test_seeded_ppo_runs_repeat(tmp_path, env_factory, pairs, study_task):
    a = _ppo(tmp_path / "a", env_factory, pairs, study_task, 80)
    a.run()
    b = _ppo(tmp_path / "b", env_factory, pairs, study_task, 80)
    b.run()
    sa, sb = a.loss.state_dict(), b.loss.state_dict()
    assert a.updates > 0 and all(torch.equal(sa[k], sb[k]) for k in sa)


def test_resumed_ppo_run_ends_with_the_same_policy(tmp_path, env_factory, pairs, study_task):
    kw = {"eval_every": 40}
    full = _ppo(tmp_path / "full", env_factory, pairs, study_task, 120, **kw)
    full.run()
    part = _ppo(tmp_path / "part", env_factory, pairs, study_task, 120, **kw)
    part.run(stop_after_episodes=40)  # "interrupted" after the checkpoint at ~40 episodes
    assert part.episodes < full.episodes
    resumed = _ppo(tmp_path / "part", env_factory, pairs, study_task, 120, seed=99, **kw)
    resumed.load_state(tmp_path / "part" / "ppo_state.pt")
    resumed.run()
    a, b = full.loss.state_dict(), resumed.loss.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert (full.episodes, full.updates) == (resumed.episodes, resumed.updates)
    assert full.metrics.rows == resumed.metrics.rows


def test_bad_ppo_config_names_the_key():
    with pytest.raises(ValueError, match=r"agent\.ppo\.lr = -0\.001: expected > 0"):
        PpoConfig(lr=-1e-3)
    with pytest.raises(ValueError, match=r"agent\.ppo\.gae_lambda = 1\.5: expected \[0, 1\]"):
        PpoConfig(gae_lambda=1.5)
    with pytest.raises(ValueError, match=r"agent\.ppo\.value_hidden_sizes"):
        PpoConfig(value_hidden_sizes=())
    # through the composed config, before any work
    with pytest.raises(ValueError, match=r"agent\.ppo\.lr = -1\.0"):
        validate_config(compose(["+experiment=ppo_warm", "agent.ppo.lr=-1"]))
    # an unknown agent is Hydra's compose error, which lists the options
    with pytest.raises(MissingConfigException, match=r"agent/unknown") as e:
        compose(["agent=unknown"])
    assert "ppo" in str(e.value) and "dqn" in str(e.value)


def test_foreign_resume_checkpoint_is_refused(tmp_path, env_factory, pairs, study_task):
    with pytest.raises(ValueError, match=r"agent\.ppo\.rollout_steps = 10: expected >= env"):
        _ppo(tmp_path, env_factory, pairs, study_task, 100, rollout_steps=10)
    trainer = _ppo(tmp_path, env_factory, pairs, study_task, 100)
    torch.save({"format": "findrl.dqn_state/1"}, tmp_path / "dqn_state.pt")
    with pytest.raises(ValueError, match=r"dqn_state\.pt: not a findrl PPO resume checkpoint"):
        trainer.load_state(tmp_path / "dqn_state.pt")
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(ValueError, match=r"junk\.pt: not a readable PPO resume checkpoint"):
        trainer.load_state(tmp_path / "junk.pt")


PPO_SMALL = [
    "agent.ppo.episodes=300",
    "agent.ppo.eval_every=150",
    "agent.ppo.rollout_steps=20",
    "agent.ppo.epochs=2",
    "trainer.eval_participants=[corpus,terse]",
]


def test_ppo_warm_end_to_end(tmp_path):
    """+experiment=ppo_warm: DAgger, PPO, the comparison tables with a ppo row; its best.pt
    loads in python -m findrl.evaluate."""
    results = train.run(compose(["+experiment=ppo_warm", *SMALL, *PPO_SMALL]), tmp_path / "run")
    assert list(results) == ["ppo", "hbatn", "expert", "random"]
    run = tmp_path / "run"
    for name in ("warmup.pt", "best.pt", "final.pt", "ppo_state.pt", "ppo.csv", "results.md"):
        assert (run / name).exists(), name
    md = (run / "results.md").read_text()
    assert md.startswith("# findrl run: agent ppo (warm start)")
    # the training participant's table, the cross-evaluation's two and the pooled one
    assert md.split("## Regret")[0].count("| ppo |") == 4, md
    out = evaluate_entry.run(compose([*SMALL, f"+policy={run / 'best.pt'}"]), tmp_path / "eval")
    assert 0.0 <= out["eval/success_rate"] <= 1.0


def test_one_torch_thread_is_the_default():
    """trainer.threads defaults to 1 (TrainerConfig, the one place): 2 collapse under load."""
    from findrl.config import group
    from findrl.experiment.config import TrainerConfig

    assert TrainerConfig().threads == 1
    assert group(compose([]), "trainer").threads == 1


def test_bad_ppo_value_stops_findrl_train_before_any_work(tmp_path, monkeypatch, capsys):
    """python -m findrl.train checks the whole config first: exit 2, one line naming the key,
    and no run folder left (no simulator was trained)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.delenv("FINDRL_DEBUG", raising=False)
    monkeypatch.setattr(sys, "argv", ["findrl.train", "+experiment=ppo_warm", "agent.ppo.lr=-1"])
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    try:
        with pytest.raises(SystemExit) as e:
            train.main()
    finally:  # Hydra's job logging wrote to the removed run folder: later tests must not
        root.handlers[:] = handlers
        root.setLevel(level)
    err = capsys.readouterr().err
    assert e.value.code == ExitCode.bad_input
    assert err.startswith("findrl.train: error: agent.ppo.lr = -1.0: expected > 0"), err
    assert list(tmp_path.iterdir()) == []


def test_warm_temperature_keeps_dagger_greedy_and_raises_entropy(
    tmp_path, env_factory, pairs, study_task, dagger_net
):
    """agent.ppo.warm_temperature divides DAgger's logits: the same greedy moves, a softer
    sampling policy (the exploration PPO's warm start starts from)."""
    obs = env_factory(256, seed=4).reset()["observation"]
    before = dagger_net(obs)
    net = copy.deepcopy(dagger_net)
    _ppo(tmp_path, env_factory, pairs, study_task, 100, net=net, warm_temperature=4.0)
    after = net(obs)
    assert torch.equal(before.argmax(-1), after.argmax(-1))
    assert torch.allclose(after, before / 4.0, atol=1e-5)

    def entropy(x):
        return torch.distributions.Categorical(logits=x).entropy().mean()

    assert entropy(after) > entropy(before) + 0.3
    with pytest.raises(ValueError, match=r"agent\.ppo\.warm_temperature = 0\.0: expected > 0"):
        PpoConfig(warm_temperature=0.0)


def test_non_eligible_penalty_shapes_only_flagged_moves(tmp_path, env_factory, pairs, study_task):
    """agent.ppo.non_eligible_penalty lowers the reward of exactly the moves a non-eligible
    rule past the precondition flags; 0 leaves the batch alone."""
    from findrl.envs.eligibility import non_eligible_rule

    trainer = _ppo(tmp_path, env_factory, pairs, study_task, 100, non_eligible_penalty=3.0)
    batch = next(iter(trainer.collector))
    reward = batch["next", "reward"].clone()
    action = batch["action"]
    allowed = batch["action_mask"].gather(-1, action.unsqueeze(-1)).squeeze(-1)
    act = trainer.env.base_env.pairs_of_action()[action]
    flagged = non_eligible_rule(batch["state"], act, allowed, study_task) > 1
    assert flagged.any() and (~flagged).any()
    trainer.shape(batch)
    diff = (reward - batch["next", "reward"]).squeeze(-1)
    assert torch.equal(diff, 3.0 * flagged.float())
    off = _ppo(tmp_path / "off", env_factory, pairs, study_task, 100)
    b2 = batch.clone()
    off.shape(b2)
    assert torch.equal(b2["next", "reward"], batch["next", "reward"])
    with pytest.raises(ValueError, match=r"agent\.ppo\.non_eligible_penalty = -1\.0"):
        PpoConfig(non_eligible_penalty=-1.0)
