from __future__ import annotations

import itertools

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from findrl.corpus.expert_table import ExpertTable
from findrl.envs import Col, FindEnv, FindEnvConfig, RewardConfig
from findrl.envs.make import ErrorConfig, PreconditionMode
from findrl.policies import CorpusExpertPolicy, RandomPolicy, expert_lookup
from findrl.task import EldAction, HelAction

from .conftest import RULE_DATA, make_env

#: Measured with the fixtures' simulator (100-trial corpus, seed 0), batch 2048, 20 turns:
#: expert success 0.65 at error 0 and 0.61 at error 0.25; random 0.56 and 0.56 (the expert
#: table backing off from contexts under MIN_CONTEXT_ROWS moves; without it 0.35 and 0.37).
EXPERT_SUCCESS_BOUND = {0.0: 0.55, 0.25: 0.5}


_env = make_env


@pytest.mark.parametrize(
    ("p", "mode", "obs", "reward"),
    list(
        itertools.product(
            [0.0, 0.25],
            list(PreconditionMode),
            ["paper", "realistic"],
            [RewardConfig(), RewardConfig(step=0.0, success=1.0, failure=0.0)],
        )
    ),
)
def test_every_combination_passes_check_env_specs(
    study_task, study_simulator, study_opening, p, mode, obs, reward
):
    env = _env(study_task, study_simulator, study_opening, p=p, mode=mode, obs=obs, reward=reward)
    check_env_specs(env, seed=0)


def test_base_env_passes_check_env_specs(study_task, study_simulator, study_opening):
    check_env_specs(
        FindEnv(FindEnvConfig(batch_size=5), study_simulator, study_task, study_opening)
    )


def _rollout(env, policy, steps=20):
    return env.rollout(steps, policy, break_when_any_done=False)


def test_seeded_rollouts_repeat_exactly(study_task, study_simulator, study_opening):
    def run(seed):
        env = _env(study_task, study_simulator, study_opening, batch=32, seed=seed)
        return _rollout(env, RandomPolicy(env.base_env.n_pairs, seed=seed), 30)

    a, b, c = run(3), run(3), run(4)
    assert (a == b).all()
    assert not torch.equal(a["next", "state"], c["next", "state"])


def _episode_stats(td):
    """Success and turns of each env's first episode in a rollout."""
    done = td["next", "done"].squeeze(-1)
    term = td["next", "terminated"].squeeze(-1)
    first = done.float().argmax(1)
    ended = done.any(1)
    success = term.gather(1, first.unsqueeze(1)).squeeze(1) & ended
    return success.float().mean().item(), (first + 1)[ended].float().mean().item()


@pytest.mark.parametrize("p", [0.0, 0.25])
def test_corpus_expert_succeeds_and_beats_random(
    study_task, study_simulator, study_opening, study_corpus, p
):
    env = _env(study_task, study_simulator, study_opening, batch=2048, p=p, max_turns=20)
    expert = CorpusExpertPolicy(
        ExpertTable.from_trials(study_corpus, study_task), study_task, env.base_env.pairs
    )
    s_exp, turns_exp = _episode_stats(_rollout(env, expert, 20))
    env.set_seed(0)
    s_rand, turns_rand = _episode_stats(_rollout(env, RandomPolicy(env.base_env.n_pairs), 20))
    assert s_exp >= EXPERT_SUCCESS_BOUND[p] and s_exp > s_rand
    assert 2 <= turns_exp <= 20 and 2 <= turns_rand <= 20
    assert turns_exp < turns_rand


def test_expert_table_from_the_published_format_drives_the_env(
    study_task, study_simulator, study_opening
):
    if not RULE_DATA.exists():
        pytest.skip(f"{RULE_DATA} is absent")
    env = _env(study_task, study_simulator, study_opening, batch=256)
    expert = CorpusExpertPolicy(
        ExpertTable.from_rule_data(RULE_DATA), study_task, env.base_env.pairs
    )
    td = _rollout(env, expert, 20)
    # (ELD gave O_T, state (1, 0, 0)) -> the real helpers' commonest move: request L
    pairs = env.base_env.pairs
    first = td[:, 0]
    in_state = (first["hel_state"] == torch.tensor([1, 0, 0])).all(-1)
    # (ELD instructed: the corpus' ELD also asks "have you seen my cup?", which a helper negates)
    instructed = first["eld_move"][:, 1] == study_task.da_index("instruct")
    gave_ot = (first["eld_move"][:, 0] == EldAction.give_ot) & instructed & in_state
    assert gave_ot.any()
    assert {pairs[a][0] for a in first["action"][gave_ot].tolist()} <= {"request_l", "acknowledge"}


def test_expert_keeps_a_context_with_data_and_backs_off_from_a_thin_one(study_task):
    pairs = list(study_task.hel_pairs)
    check, instruct = study_task.da_index("check"), study_task.da_index("instruct")
    thin = (check, int(EldAction.give_ot), 1, 0, 0)
    rows = [thin] * 3 + [(instruct, int(EldAction.give_ot), 1, 0, 0)] * 10
    acts = [int(HelAction.negate)] * 3 + [int(HelAction.request_l)] * 10
    rows += [(0, int(EldAction.none), 0, 0, 0)] * 20
    acts += [int(HelAction.request_ot)] * 20

    def action(table, ctx, min_rows):
        return pairs[int(expert_lookup(table, study_task, pairs, min_rows)[ctx])][0]

    table = ExpertTable.from_rows(rows, acts)
    # 3 moves: (give_ot, state) decides; with min_rows 1 the context itself (the paper's rule)
    assert action(table, thin, 8) == "request_l"
    assert action(table, thin, 1) == "negate"
    # a DA the table never shows after give_ot in this state: the same back-off
    assert action(table, (study_task.da_index("query_yn"), *thin[1:]), 8) == "request_l"
    # a state the table never shows: the overall commonest action
    assert action(table, (0, int(EldAction.none), 2, 2, 2), 8) == "request_ot"
    # a context with enough moves keeps its own commonest action
    table = ExpertTable.from_rows(rows + [thin] * 5, acts + [int(HelAction.negate)] * 5)
    assert action(table, thin, 8) == "negate"
    with pytest.raises(ValueError, match=r"expert min_rows = 0: expected an integer >= 1"):
        expert_lookup(table, study_task, pairs, 0)


def test_episodes_end_at_success_or_after_m_turns(study_task, study_simulator, study_opening):
    env = _env(study_task, study_simulator, study_opening, batch=64, max_turns=5, mode="none")
    td = _rollout(env, RandomPolicy(env.base_env.n_pairs), 12)
    nxt = td["next"]
    turn = nxt["state"][..., Col.TURN]
    done, term, trunc = (nxt[k].squeeze(-1) for k in ("done", "terminated", "truncated"))
    assert torch.equal(done, term | trunc) and not (term & trunc).any()
    assert (turn <= 5).all() and torch.equal(trunc, (turn == 5) & ~term)
    reward = nxt["reward"].squeeze(-1)
    assert (reward[term] == 2).all() and (reward[trunc] == -2).all()
    assert (reward[~done] == -1).all()
    # after a done the env auto-resets: the next step is turn 1 of a new episode
    after = torch.zeros_like(done)
    after[:, 1:] = done[:, :-1]
    assert (turn[after] == 1).all()


def test_partial_reset_keeps_the_other_episodes(study_task, study_simulator, study_opening):
    env = _env(study_task, study_simulator, study_opening, batch=6)
    td = env.reset()
    policy = RandomPolicy(env.base_env.n_pairs)
    for _ in range(3):
        td = env.step(policy(td))["next"]
    reset = torch.tensor([True, False, True, False, False, False]).unsqueeze(-1)
    td.set("_reset", reset)
    out = env.reset(td.clone())
    keep = ~reset.squeeze(-1)
    assert torch.equal(out["state"][keep], td["state"][keep])
    assert (out["state"][~keep][:, Col.TURN] == 0).all()
    assert not out["done"][~keep].any()
    assert torch.equal(out["done"][keep], td["done"][keep])


def test_error_injection_corrupts_first_utterances(study_task, study_simulator, study_opening):
    for p, obs, expect_two in (
        (1.0, "paper", True),
        (1.0, "realistic", False),
        (0.0, "paper", False),
    ):
        env = _env(study_task, study_simulator, study_opening, batch=512, p=p, obs=obs)
        td = env.reset()
        gave = (td["eld_move"][:, 0] == EldAction.give_ot) | (
            td["eld_move"][:, 0] == EldAction.give_ot_l
        )
        assert gave.any()
        s = td["state"]
        wrong = s[:, Col.HEL_OT] != s[:, Col.TARGET]
        assert bool(wrong[gave].all()) == (p == 1.0)
        assert bool((td["hel_state"][gave, 0] == 2).all()) == expect_two
        if obs == "realistic":
            assert (td["hel_state"][gave, 0] == 1).all()  # the robot does not know yet


def test_asking_again_repairs_a_misheard_type(study_task, study_simulator, study_opening):
    env = _env(study_task, study_simulator, study_opening, batch=512, p=1.0, mode="none")
    td = env.reset()
    ask = env.base_env.pair_index("request_ot")
    for _ in range(3):
        td.set("action", torch.full((512,), ask))
        td = env.step(td)["next"]
    s = td["state"]
    heard = (s[:, Col.OT_GIVEN] == 1) & (s[:, Col.HEL_OT] >= 0)
    # ELD gave O_T again after HEL asked: only first utterances are corrupted, so most of
    # these are right now (p = 1 made every first one wrong)
    assert heard.sum() > 100
    assert (s[heard, Col.HEL_OT] == s[heard, Col.TARGET]).float().mean() > 0.5


def test_precondition_penalty_and_mask(study_task, study_simulator, study_opening):
    env = _env(study_task, study_simulator, study_opening, batch=256, p=0.0, mode="penalty")
    td = env.reset()
    no_l = td["state"][:, Col.L_GIVEN] == 0
    assert no_l.any()
    vo = env.base_env.pair_index("verify_o")
    td.set("action", torch.full((256,), vo))
    out = env.step(td)["next"]
    viol = out["precondition_violation"].squeeze(-1)
    assert torch.equal(viol, no_l | (td["state"][:, Col.OT_GIVEN] == 0))
    assert (out["reward"].squeeze(-1)[viol] == -50).all()
    assert (out["reward"].squeeze(-1)[~viol] != -50).all()
    # the move had no other effect: nothing was shown
    assert (out["state"][viol, Col.HEL_SHOWN] == -1).all()
    assert (td["action"] == vo).all()  # the agent's choice stays in the data
    masked = _env(study_task, study_simulator, study_opening, batch=256, mode="mask")
    td = masked.reset()
    for _ in range(5):
        td = masked.rand_step(td)
        assert td["action_mask"].gather(-1, td["action"].unsqueeze(-1)).all()
        td = td["next"]


def test_bad_env_config_names_the_field():
    with pytest.raises(ValueError, match=r"env.observation = 'oracle': allowed: paper, realistic"):
        FindEnvConfig(observation="oracle")
    with pytest.raises(ValueError, match=r"env\.batch_size"):
        FindEnvConfig(batch_size=0)
    with pytest.raises(ValueError, match=r"error\.p_ot"):
        ErrorConfig(p_ot=2.0)


def _mishear_per_slot(env, heard_ot, heard_l, hel_ot, hel_loc, target, intended, p):
    """FindEnv._mishear as it was before both slots were drawn in one pass (the reference)."""
    rows = (heard_ot | heard_l).nonzero().squeeze(1)
    if not rows.numel():
        return hel_ot, hel_loc
    p_ot, p_l = p[0].tolist()
    u = env._rand(rows.numel(), 4)
    if env.n_obj > 1:
        flip = heard_ot.index_select(0, rows) & (u[:, 0] < p_ot)
        wrong = target.index_select(0, rows) + 1 + (u[:, 2] * (env.n_obj - 1)).long()
        value = torch.where(flip, wrong % env.n_obj, hel_ot.index_select(0, rows))
        hel_ot = hel_ot.index_copy(0, rows, value.to(hel_ot.dtype))
    if env.n_loc > 1:
        flip = heard_l.index_select(0, rows) & (u[:, 1] < p_l)
        wrong = intended.index_select(0, rows) + 1 + (u[:, 3] * (env.n_loc - 1)).long()
        value = torch.where(flip, wrong % env.n_loc, hel_loc.index_select(0, rows))
        hel_loc = hel_loc.index_copy(0, rows, value.to(hel_loc.dtype))
    return hel_ot, hel_loc


@pytest.mark.parametrize("n_loc", [None, 1])
@pytest.mark.parametrize("p", [(0.0, 0.0), (0.25, 0.6), (1.0, 1.0)])
def test_mishear_matches_the_per_slot_reference(
    study_task, study_simulator, study_opening, p, n_loc
):
    """Same values, same draws from the generator; a slot with one value is never misheard."""
    env = FindEnv(FindEnvConfig(batch_size=4), study_simulator, study_task, study_opening)
    if n_loc is not None:  # as for a task with one location
        env.n_loc = n_loc
        env._mishear_n = torch.tensor([[env.n_obj], [n_loc]])
        env._mishear_span = (env._mishear_n - 1).float()
    g = torch.Generator().manual_seed(5)
    n, dt = 300, torch.int16
    heard_ot, heard_l = (torch.rand(n, generator=g) < 0.4 for _ in range(2))
    target = torch.randint(env.n_obj, (n,), generator=g, dtype=dt)
    intended = torch.randint(-1, env.n_loc, (n,), generator=g, dtype=dt)
    hel_ot = torch.where(heard_ot, target, torch.randint(-1, env.n_obj, (n,), generator=g))
    hel_loc = torch.where(heard_l, intended, torch.randint(-1, env.n_loc, (n,), generator=g))
    hel_ot, hel_loc = hel_ot.to(dt), hel_loc.to(dt)
    prob = torch.tensor([p]).expand(n, 2)
    args = (heard_ot, heard_l, hel_ot, hel_loc, target, intended, prob)
    env._set_seed(7)
    got = env._mishear(*args)
    after_got = env._rand(1)
    env._set_seed(7)
    want = _mishear_per_slot(env, *args)
    assert torch.equal(env._rand(1), after_got)  # as many uniforms drawn
    for g_, w in zip(got, want, strict=True):
        assert g_.dtype == w.dtype and torch.equal(g_, w)
    if p == (1.0, 1.0):  # every slot heard for the first time is misheard, if it can be
        assert (got[0] != hel_ot)[heard_ot].all()
        assert (got[1] != hel_loc)[heard_l].all() == (n_loc is None)
    if n_loc == 1:
        assert torch.equal(got[1], hel_loc)
