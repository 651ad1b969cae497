"""The simulator's blind spots: counterfactual examples, the simulated answer, the policies."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDictBase

from findrl.envs.find_env import Col
from findrl.evaluation import evaluate_policy
from findrl.modules import SimulatorFeatures, examples_from_trials
from findrl.modules.counterfactual import (
    COUNTERFACTUAL_RULES,
    LOOKS,
    counterfactual_examples,
    previous_hel_actions,
)
from findrl.policies import HbatnPolicy
from findrl.task import EldAction, HelAction
from findrl.trainers import SimulatorTrainer, SimulatorTrainerConfig

from .conftest import make_env

_REQUESTS = (EldAction.give_ot, EldAction.give_l, EldAction.give_ot_l)
_GIVES_L = (EldAction.give_l, EldAction.give_ot_l)


@pytest.fixture(scope="module")
def plain_simulator(study_task, study_corpus):
    """The simulator as it was before the fix: trained on the real moves only."""
    trainer = SimulatorTrainer(
        study_task, study_corpus, cfg=SimulatorTrainerConfig(counterfactual=False)
    )
    trainer.fit()
    return trainer.model


def test_examples_follow_the_rule_table(study_task, study_corpus):
    feats = SimulatorFeatures(study_task)
    col = {n: i for i, n in enumerate(feats.names)}
    cf = counterfactual_examples(study_corpus, study_task)
    real = examples_from_trials(study_corpus, study_task)
    assert len(previous_hel_actions(study_corpus)) == real.batch_size[0]
    codes = cf["codes"]
    assert cf.batch_size[0] > real.batch_size[0]  # every rule, every DA of its moves
    assert sorted(set(cf["rule"].tolist())) == list(range(len(COUNTERFACTUAL_RULES)))
    # ELD says nothing new and its beliefs stay as they were
    assert (cf["action"] == EldAction.none).all()
    assert (cf["da"] == study_task.da_index("none")).all()
    for h in ("belief_ot", "belief_l", "belief_o"):
        assert torch.equal(cf[h], codes[:, col[h]]), h
    # each example is one of its rule's moves, bare, after one of its rule's ELD moves
    for ri, rule in enumerate(COUNTERFACTUAL_RULES):
        mine = codes[cf["rule"] == ri]
        assert set(mine[:, col["hel_action"]].tolist()) <= {int(a) for a in rule.hel_actions}
        assert set(mine[:, col["eld_prev_action"]].tolist()) <= {int(a) for a in rule.eld_actions}
    for name in ("pointing_kind", "ho_action", "hel_ot", "loc_has_target", "shown_is_target"):
        assert (codes[:, col[name]] == 0).all(), name
    # a rule that does not override the corpus adds only inputs the corpus never shows
    radix = torch.cumprod(torch.cat([torch.ones(1, dtype=torch.long), feats.sizes[:-1]]), 0)
    seen = (real["codes"] * radix).sum(-1)
    novel_rules = [i for i, r in enumerate(COUNTERFACTUAL_RULES) if not r.overrides_corpus]
    novel = torch.isin(cf["rule"], torch.tensor(novel_rules))
    assert novel.any() and not torch.isin((codes[novel] * radix).sum(-1), seen).any()


def test_negate_after_a_look_is_left_to_the_corpus(study_task, study_corpus):
    """HEL's "no" right after its own verify_l / verify_o is "it's not here": the corpus
    answers it, so no counterfactual negate copies such a context (an affirm may)."""
    prev = torch.tensor(previous_hel_actions(study_corpus))
    looked = torch.isin(prev, torch.tensor([int(a) for a in LOOKS]))
    cf = counterfactual_examples(study_corpus, study_task)
    col = SimulatorFeatures(study_task).names.index("hel_action")
    neg = cf["codes"][:, col] == HelAction.negate
    after_look = looked[cf["source"]]
    assert neg.any() and after_look.any()
    assert not (neg & after_look).any()
    # the copied context is the source example's own
    real = examples_from_trials(study_corpus, study_task)
    assert torch.equal(cf["trial"], real["trial"][cf["source"]])


def _answers(env, pair: int) -> tuple[torch.Tensor, torch.Tensor]:
    """ELD's opening action and its answer to HEL's first move ``pair``, per episode."""
    env.set_seed(3)
    td = env.reset()
    opening = td["state"][:, Col.ELD_ACTION].long()
    td["action"] = torch.full(opening.shape, pair)
    answer = env.step(td)["next", "state"][:, Col.ELD_ACTION].long()
    return opening, answer


@pytest.mark.parametrize(("action", "da"), [("negate", "reply_n"), ("negate", "state_n")])
def test_a_no_to_a_request_gets_no_new_location(
    study_task, study_simulator, study_opening, plain_simulator, action, da
):
    """The simulator's distribution (sampled in the env): a "No" answering ELD's request or
    instruction names no location in >= 90% of draws (measured 93% on the default corpus,
    which since gained ELD's acknowledgements and every DA; 96.5% before); trained on the real
    moves only, it named one in 54%."""
    shares = []
    for sim in (study_simulator, plain_simulator):
        env = make_env(study_task, sim, study_opening, batch=3000)
        opening, answer = _answers(env, env.base_env.pair_index(action, da))
        asked = torch.isin(opening, torch.tensor([int(a) for a in _REQUESTS]))
        assert asked.sum() > 1000
        gives_l = torch.isin(answer[asked], torch.tensor([int(a) for a in _GIVES_L]))
        shares.append(float(gives_l.float().mean()))
    fixed, plain = shares
    assert fixed <= 0.10, shares
    assert plain >= 0.3, shares  # the blind spot the counterfactual examples close


@pytest.mark.parametrize("action", ["affirm", "negate", "acknowledge"])
def test_a_response_to_silence_gets_silence(study_task, study_simulator, study_opening, action):
    env = make_env(study_task, study_simulator, study_opening, batch=3000)
    opening, answer = _answers(env, env.base_env.pair_index(action))
    silent = opening == EldAction.none
    assert silent.sum() > 300
    assert float((answer[silent] == EldAction.none).float().mean()) >= 0.95


class _OpenWith(torch.nn.Module):
    """HEL opens every episode with ``pair``, then plays HBATN."""

    def __init__(self, pair: int, then: HbatnPolicy) -> None:
        super().__init__()
        self.pair, self.then = pair, then

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        first = td["state"][:, Col.TURN] == 0
        td = self.then(td)
        td["action"] = torch.where(first, self.pair, td["action"])
        return td


def test_the_exploit_no_longer_pays(study_task, study_simulator, study_opening, plain_simulator):
    """Opening with a "No" then playing HBATN: a turn lost on the fixed simulator, and worse
    than on the plain one (where, on the corpus before ELD acknowledged HEL's "no", it paid)."""
    gains = []
    for sim in (study_simulator, plain_simulator):
        env = make_env(study_task, sim, study_opening, batch=500)
        hbatn = HbatnPolicy(study_task, env.base_env.pairs)
        neg = _OpenWith(env.base_env.pair_index("negate", "reply_n"), hbatn)
        a = evaluate_policy(env, hbatn, 1000, 20, seed=4)
        b = evaluate_policy(env, neg, 1000, 20, seed=4)
        gains.append(b.avg_return - a.avg_return)
    fixed, plain = gains
    assert fixed < 0 and fixed < plain - 0.5, gains


def test_counterfactual_config_is_checked_and_switchable(study_task, study_corpus):
    with pytest.raises(ValueError, match=r"simulator\.trainer\.counterfactual_weight = 0\.0"):
        SimulatorTrainerConfig(counterfactual_weight=0.0)
    off = SimulatorTrainer(
        study_task, study_corpus, cfg=SimulatorTrainerConfig(counterfactual=False)
    )
    on = SimulatorTrainer(study_task, study_corpus)
    assert off.counterfactual_examples.batch_size[0] == 0
    assert on.counterfactual_examples.batch_size[0] > on.train_examples.batch_size[0]
    # drawn from the training trials only: Table 1's held-out trials stay unseen
    assert torch.equal(on.test_examples["codes"], off.test_examples["codes"])
    held_out = {study_corpus[i].id for i in on.test_trials + on.val_trials}
    train_ids = [study_corpus[i].id for i in on.train_trials]
    assert all(train_ids[int(t)] not in held_out for t in on.counterfactual_examples["trial"])


def _first_moves(env, actor, n: int, seed: int) -> torch.Tensor:
    """The greedy policy's first HEL action in ``n`` seeded episodes."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        env.set_seed(seed)
        pair = actor(env.reset()).get("action").reshape(-1)[:n]
    return env.base_env.pairs_of_action().index_select(0, pair)


@pytest.mark.slow
def test_a_warm_dqn_does_not_open_with_yes_or_no(
    tmp_path, study_task, study_simulator, study_opening, study_corpus
):
    """dqn_warm in small (DAgger 4 iterations as in test_agent.py, DQN 1,500 episodes) on the
    fixed simulator: no greedy first move is an affirm or a negate. (At 900 episodes the
    network is still near its warm start and answers 5% of "can you look in the drawer?" with
    "yes", a turn lost; the full runs of bench/exploit_share.py open with none.)"""
    from findrl.corpus.expert_table import ExpertTable
    from findrl.modules.qnet import HelQNetwork, load_qnet, logits_as_q_values
    from findrl.policies import CorpusExpertPolicy
    from findrl.trainers.dagger import DaggerConfig, DaggerTrainer, corpus_examples
    from findrl.trainers.dqn import BufferConfig, DqnConfig, DqnTrainer, make_actor

    def env(batch: int, max_turns: int = 20, seed: int = 0):
        return make_env(
            study_task, study_simulator, study_opening, batch=batch, max_turns=max_turns, seed=seed
        )

    pairs = env(1).base_env.pairs
    table = ExpertTable.from_trials(study_corpus, study_task)
    torch.manual_seed(0)
    net = HelQNetwork(30, len(pairs))
    DaggerTrainer(
        env(16, 25, seed=1),
        net,
        CorpusExpertPolicy(table, study_task, pairs),
        DaggerConfig(iterations=4, episodes_per_iteration=16, warmup_iteration=3, epochs=5),
        tmp_path,
        task=study_task,
        pairs=pairs,
        initial=corpus_examples(table, study_task, pairs),
    ).run()
    net, _ = load_qnet(tmp_path / "warmup.pt", pairs, study_task.name, 30)
    logits_as_q_values(net, 0.1, -5.0)
    cfg = DqnConfig(episodes=1500, eval_every=500, log_every=100, eps_decay_episodes=900,
                    learning_starts=500)  # fmt: skip
    trainer = DqnTrainer(
        env(64), net, cfg, BufferConfig(size=20_000), tmp_path, task=study_task, pairs=pairs,
        masked=False, tensorboard=False,
    )  # fmt: skip
    trainer.run()
    act = _first_moves(env(1000), make_actor(trainer.net.eval(), len(pairs), False), 1000, 9)
    yes_no = (act == HelAction.affirm) | (act == HelAction.negate)
    counts = ", ".join(f"{HelAction(int(a)).name} {int((act == a).sum())}" for a in act.unique())
    assert not yes_no.any(), f"first moves: {counts}"
