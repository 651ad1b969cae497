"""Personas (held-out participants): parameter checks, the env's batched user model, and each
persona's defining statistic (PERSONAS.md)."""

from __future__ import annotations

import hashlib

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from findrl.envs.find_env import N_COLS, Col
from findrl.participants import PERSONAS, Persona, persona
from findrl.policies import HbatnPolicy, RandomPolicy
from findrl.task import EldAction, HelAction

from .conftest import make_env

# -- the dataclasses ------------------------------------------------------------------------


def test_registry_has_the_nine_personas_by_their_config_names():
    assert list(PERSONAS) == [
        "terse",
        "over_informative",
        "vague",
        "wrong_then_corrects",
        "changes_mind",
        "gestures_only",
        "uncertain",
        "impatient",
        "literal",
    ]
    for name, cls in PERSONAS.items():
        p = cls()
        assert p.name == name == cls.NAME
        assert "name" not in p.params() and "knows_location_prob" in p.params()


def test_persona_builds_by_name_with_parameters():
    p = persona("impatient", patience=5)
    assert p.patience == 5 and p.name == "impatient"
    assert persona("changes_mind", min_turn=3, max_turn=3).max_turn == 3
    assert persona("uncertain").knows_location_prob == 0.0
    assert persona("terse", knows_location_prob=0.5).knows_location_prob == 0.5


def test_unknown_persona_names_the_allowed_ones():
    with pytest.raises(
        ValueError,
        match=r"participant = 'patient': unknown persona; allowed: "
        r"terse, over_informative, .*literal",
    ):
        persona("patient")


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("terse", {"max_words": 0}, r"participant.max_words = 0: expected an integer at least 1"),
        ("over_informative", {"p_both": 1.5}, r"participant.p_both = 1.5: expected a probability"),
        ("vague", {"p_vague": -0.1}, r"participant.p_vague = -0.1: expected a probability"),
        ("wrong_then_corrects", {"p_self_correct": 2}, r"participant.p_self_correct = 2: "),
        ("changes_mind", {"min_turn": 0}, r"participant.min_turn = 0: expected an integer"),
        (
            "changes_mind",
            {"min_turn": 4, "max_turn": 3},
            r"participant.max_turn = 3: expected an integer at least 4",
        ),
        ("gestures_only", {"p_silent": "a"}, r"participant.p_silent = 'a': expected a prob"),
        ("uncertain", {"p_wrong_guess": 1.01}, r"participant.p_wrong_guess = 1.01"),
        ("impatient", {"patience": 0}, r"participant.patience = 0: expected an integer at least 1"),
        ("impatient", {"patience": 2.5}, r"participant.patience = 2.5: expected an integer"),
        ("literal", {"p_confused": True}, r"participant.p_confused = True: expected a prob"),
        ("terse", {"knows_location_prob": 3.0}, r"participant.knows_location_prob = 3.0"),
        ("terse", {"name": "vague"}, r"participant.name = 'vague': expected 'terse'"),
    ],
)
def test_parameter_out_of_range_is_an_error_naming_key_value_and_range(name, params, message):
    with pytest.raises(ValueError, match=message):
        persona(name, **params)


def test_a_persona_class_rejects_another_name():
    with pytest.raises(ValueError, match=r"participant.name = 'terse': expected 'vague'"):
        PERSONAS["vague"](name="terse")


# -- the config group ---------------------------------------------------------------------


def test_participant_options_are_corpus_each_persona_and_all():
    from findrl.paths import CONF_DIR

    options = {p.stem for p in (CONF_DIR / "participant").glob("*.yaml")}
    assert options == {"corpus", "all", *PERSONAS}


def test_participants_of_the_composed_group():
    from findrl.config import compose
    from findrl.participants import participants_of

    assert participants_of(compose()) == {"corpus": None}
    one = participants_of(compose(["participant=impatient", "participant.patience=5"]))
    assert one == {"impatient": persona("impatient", patience=5)}
    every = participants_of(compose(["participant=all"]))
    assert list(every) == ["corpus", *PERSONAS] and every["corpus"] is None
    assert all(type(every[n]) is PERSONAS[n] for n in PERSONAS)
    # the group's node alone, as a plain mapping, works the same
    some = {"name": "all", "personas": ["vague"], "include_corpus": False}
    assert list(participants_of(some)) == ["vague"]
    with pytest.raises(ValueError, match=r"participant.personas: 'bob' is not a persona"):
        participants_of({"name": "all", "personas": ["terse", "bob"]})
    with pytest.raises(ValueError, match=r"participant.name = 'bob': expected one of corpus"):
        participants_of({"name": "bob"})


def test_unknown_persona_is_a_compose_time_error_naming_the_options():
    from hydra.errors import MissingConfigException

    from findrl.config import compose

    with pytest.raises(MissingConfigException, match=r"participant/patient(.|\n)*impatient"):
        compose(["participant=patient"])


def test_out_of_range_parameter_fails_in_the_validation_pass_after_compose():
    from findrl.config import compose
    from findrl.participants import participants_of

    cfg = compose(["participant=impatient", "participant.patience=0"])
    with pytest.raises(ValueError, match=r"participant.patience = 0: expected an integer at"):
        participants_of(cfg)


def test_a_wrong_type_fails_at_compose():
    from hydra.errors import ConfigCompositionException

    from findrl.config import compose

    with pytest.raises(ConfigCompositionException, match=r"participant.patience=abc"):
        compose(["participant=impatient", "participant.patience=abc"])


# -- the env ------------------------------------------------------------------------------

#: sha256 of a seeded rollout (batch 64, 100 steps, random policy, error 0.25, penalty) of the
#: neural-simulator env on the shipped simulator (tests/data/find_study_simulator.pt: one
#: trained in the session differs between CPUs). Taken on 472596f's env (its digest equals
#: 2c5d6f8's, from before FindEnv had a user model): the simulator path must stay bit-identical.
SIMULATOR_DIGEST = "bb1208677d16ddf694f19e2987ea1fdcfb466dafec020781435e0089f9c4febe"


def _persona_env(task, sim, opening, who, *, batch=512, p=0.0, mode="penalty", seed=0, turns=20):
    from findrl.envs import FindEnvConfig
    from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env

    return build_env(
        task,
        sim,
        opening,
        FindEnvConfig(batch_size=batch, max_turns=turns),
        ErrorConfig(p_ot=p, p_l=p),
        PreconditionConfig(mode=mode),
        seed=seed,
        participant=who if who is None or isinstance(who, Persona) else persona(who),
    )


def _rollout(env, policy, steps):
    return env.rollout(steps, policy, break_when_any_done=False)


def _hbatn(env):
    return HbatnPolicy(env.base_env.task, env.base_env.pairs)


def _random(env, seed=0):
    return RandomPolicy(env.base_env.n_pairs, seed=seed)


def test_the_simulator_path_is_bit_identical(study_task, saved_study_simulator, study_opening):
    env = make_env(study_task, saved_study_simulator, study_opening, batch=64, seed=7)
    td = _rollout(env, RandomPolicy(env.base_env.n_pairs, seed=7), 100)
    h = hashlib.sha256()
    for k in ("state", "reward", "done", "observation"):
        h.update(td["next", k].contiguous().numpy().tobytes())
    h.update(td["state"].contiguous().numpy().tobytes())
    assert h.hexdigest() == SIMULATOR_DIGEST


@pytest.mark.parametrize("name", list(PERSONAS))
def test_every_persona_passes_check_env_specs(study_task, study_simulator, study_opening, name):
    env = _persona_env(study_task, study_simulator, study_opening, name, batch=8, p=0.25)
    check_env_specs(env, seed=0)
    assert env.base_env.user.persona == persona(name)


def test_seeded_persona_rollouts_repeat_exactly(study_task, study_simulator, study_opening):
    for name in PERSONAS:
        env = _persona_env(study_task, study_simulator, study_opening, name, batch=64, p=0.25)
        runs = []
        for _ in range(2):
            env.set_seed(3)
            runs.append(_rollout(env, _random(env, 3), 8))
        assert (runs[0] == runs[1]).all(), name
        env.set_seed(4)
        assert not torch.equal(env.reset()["state"], runs[0]["state"][:, 0]), name


def _eld(td):
    """ELD's (action, DA) after each step, and HEL's action (its pair's action) before it."""
    return td["next", "eld_move"][..., 0], td["next", "eld_move"][..., 1]


def _gives(action):
    return (
        (action == EldAction.give_ot)
        | (action == EldAction.give_l)
        | (action == EldAction.give_ot_l)
    )


def test_terse_never_gives_both_and_negates_bare(study_task, study_simulator, study_opening):
    env = _persona_env(study_task, study_simulator, study_opening, "terse", p=0.25)
    td = _rollout(env, _random(env), 30)
    action, _ = _eld(td)
    opening = td["eld_move"][:, 0, 0]
    assert _gives(action).sum() > 1000
    assert not (action == EldAction.give_ot_l).any() and not (opening == EldAction.give_ot_l).any()
    # a negation names nothing: after HEL's verify_ot its O_T stays; after its verify_l its
    # location stays the one it looked at
    hel = env.base_env.pairs_of_action()[td["action"]]
    before, after = td["state"], td["next", "state"]
    neg = action == EldAction.negate
    vot, vl = neg & (hel == HelAction.verify_ot), neg & (hel == HelAction.verify_l)
    assert vot.sum() > 50 and vl.sum() > 50
    assert torch.equal(after[vot][:, Col.HEL_OT], before[vot][:, Col.HEL_OT])
    assert torch.equal(after[vl][:, Col.HEL_LOC], after[vl][:, Col.LAST_LOC])
    # the rational ELD corrects in the same breath
    env = _persona_env(study_task, study_simulator, study_opening, "vague")
    td = _rollout(env, _random(env), 30)
    hel = env.base_env.pairs_of_action()[td["action"]]
    vl = (_eld(td)[0] == EldAction.negate) & (hel == HelAction.verify_l)
    after = td["next", "state"]
    assert (after[vl][:, Col.HEL_LOC] != after[vl][:, Col.LAST_LOC]).float().mean() > 0.5


def test_over_informative_gives_both_at_once(study_task, study_simulator, study_opening):
    env = _persona_env(study_task, study_simulator, study_opening, "over_informative")
    td = _rollout(env, _hbatn(env), 20)
    action = torch.cat([td["eld_move"][:, 0, 0], _eld(td)[0].flatten()])
    gives = _gives(action)
    assert gives.sum() > 500
    assert (action[gives] == EldAction.give_ot_l).float().mean() >= 0.8


def test_vague_names_the_kind_and_hel_guesses_the_colour(
    study_task, study_simulator, study_opening
):
    p_vague = 0.8
    env = _persona_env(study_task, study_simulator, study_opening, "vague", batch=4096)
    s = env.reset()["state"]  # the opening names O_T
    kind = env.base_env._kind_of
    target, hel_ot = s[:, Col.TARGET].long(), s[:, Col.HEL_OT].long()
    assert (hel_ot >= 0).all() and torch.equal(kind[hel_ot], kind[target])
    same = (kind.unsqueeze(0) == kind[target].unsqueeze(1)).sum(1).float()  # of the kind
    bound = p_vague * ((same - 1) / same).mean().item()  # share of same-kind distractors
    wrong = (hel_ot != target).float().mean().item()
    assert wrong >= bound - 0.03  # expected: the bound; 0.03 is about four standard errors
    # the rational ELD (terse) names the colour: HEL has the target
    terse = _persona_env(study_task, study_simulator, study_opening, "terse", batch=512)
    s = terse.reset()["state"]
    assert torch.equal(s[:, Col.HEL_OT], s[:, Col.TARGET])


def test_wrong_then_corrects_names_another_colour_first_then_the_target(
    study_task, study_simulator, study_opening
):
    env = _persona_env(
        study_task, study_simulator, study_opening, "wrong_then_corrects", batch=2048, mode="none"
    )
    td = env.reset()
    s = td["state"]
    kind = env.base_env._kind_of
    first_wrong = s[:, Col.HEL_OT] != s[:, Col.TARGET]
    assert first_wrong.float().mean() >= 0.7
    assert torch.equal(kind[s[:, Col.HEL_OT].long()], kind[s[:, Col.TARGET].long()])
    # HEL holds up what it heard: ELD corrects (or has corrected itself) to the target
    td.set("action", torch.full((2048,), env.base_env.pair_index("verify_ot")))
    nxt = env.step(td)["next"]
    s = nxt["state"]
    assert torch.equal(s[first_wrong, Col.HEL_OT], s[first_wrong, Col.TARGET])
    action = nxt["eld_move"][:, 0]
    said = action[first_wrong]  # "no, the red one", or "no wait, the red one" unasked
    assert ((said == EldAction.negate) | (said == EldAction.give_ot)).all()
    assert (action[~first_wrong] == EldAction.affirm).all()


def test_wrong_then_corrects_corrects_itself_at_its_next_move(
    study_task, study_simulator, study_opening
):
    env = _persona_env(
        study_task, study_simulator, study_opening, "wrong_then_corrects", batch=2048
    )
    td = env.reset()
    wrong = td["state"][:, Col.HEL_OT] != td["state"][:, Col.TARGET]
    td.set("action", torch.full((2048,), env.base_env.pair_index("acknowledge")))
    nxt = env.step(td)["next"]
    fixed = nxt["state"][:, Col.HEL_OT] == nxt["state"][:, Col.TARGET]
    share = fixed[wrong].float().mean().item()
    assert 0.4 < share < 0.6  # p_self_correct = 0.5
    assert (nxt["eld_move"][wrong & fixed, 0] == EldAction.give_ot).all()


def _episodes(td):
    """Per step: whether the row's episode ended there, and whether it succeeded."""
    return td["next", "done"].squeeze(-1), td["next", "terminated"].squeeze(-1)


def test_changes_mind_switches_target_and_success_is_for_the_final_one(
    study_task, study_simulator, study_opening
):
    env = _persona_env(study_task, study_simulator, study_opening, "changes_mind")
    td = _rollout(env, _hbatn(env), 30)
    done, success = _episodes(td)
    before, after = td["state"], td["next", "state"]
    changed = after[..., Col.TARGET] != before[..., Col.TARGET]  # within a step: no reset
    # episodes: those that ended in the rollout; did their target change on the way?
    episode = torch.cat([torch.zeros_like(done[:, :1]), done[:, :-1]], 1).long().cumsum(1)
    ended = done.sum().item()
    assert ended >= 1500
    n_changed = 0
    for row in range(done.shape[0]):  # a test's bookkeeping, not the env's
        ids = episode[row][done[row]]
        n_changed += int(torch.isin(ids, episode[row][changed[row]]).sum())
    assert n_changed / ended >= 0.4
    # success only where HEL shows the final target; its location follows it
    fin = after[success]
    assert torch.equal(fin[:, Col.HEL_SHOWN], fin[:, Col.TARGET])
    placement = after[..., N_COLS : N_COLS + env.base_env.n_obj]
    loc = placement.gather(-1, after[..., Col.TARGET].long().unsqueeze(-1)).squeeze(-1)
    assert torch.equal(loc, after[..., Col.TARGET_LOC])


def test_gestures_only_points_without_words(study_task, study_simulator, study_opening):
    env = _persona_env(study_task, study_simulator, study_opening, "gestures_only")
    td = _rollout(env, _random(env), 30)
    action, da = _eld(td)
    give_l = action == EldAction.give_l
    assert give_l.sum() > 300
    assert (da[give_l] == study_task.da_index("none")).float().mean() >= 0.8
    assert not (action == EldAction.give_ot_l).any()


def test_uncertain_often_does_not_know(study_task, study_simulator, study_opening):
    env = _persona_env(study_task, study_simulator, study_opening, "uncertain")
    td = _rollout(env, _random(env), 30)
    action, da = _eld(td)
    hel = env.base_env.pairs_of_action()[td["action"]]
    asked = hel == HelAction.request_l
    assert asked.sum() > 300
    no_loc = ~((action == EldAction.give_l) | (action == EldAction.give_ot_l))
    assert no_loc[asked].float().mean() >= 0.4
    assert (da[asked & no_loc] == study_task.da_index("reply_w")).all()  # "I don't know"


@pytest.mark.parametrize("policy", ["hbatn", "random"])
def test_impatient_gives_up_after_patience_turns(
    study_task, study_simulator, study_opening, policy
):
    patience = 3
    who = persona("impatient", patience=patience)
    env = _persona_env(study_task, study_simulator, study_opening, who)
    td = _rollout(env, _hbatn(env) if policy == "hbatn" else _random(env), 30)
    done, success = _episodes(td)
    turn = td["next", "state"][..., Col.TURN]
    assert (turn <= patience).all()
    gave_up = done & ~success
    assert gave_up.sum() > 0 and (turn[gave_up] == patience).all()
    assert (
        td["next", "reward"].squeeze(-1)[
            gave_up & ~td["next", "precondition_violation"].squeeze(-1)
        ]
        == -2
    ).all()


def _new_location_after_yes_no(env, td):
    """Share of ELD's answers that name a NEW location, among HEL's affirm/negate right after
    an ELD give (HEL's negation not a "not here")."""
    action, _ = _eld(td)
    hel = env.base_env.pairs_of_action()[td["action"]]
    before, after = td["state"], td["next", "state"]
    prev = before[..., Col.ELD_ACTION]
    yes_no = (hel == HelAction.affirm) | (hel == HelAction.negate)
    odd = yes_no & _gives(prev) & (after[..., Col.TURN] > 0)
    names_l = (action == EldAction.give_l) | (action == EldAction.give_ot_l)
    new = names_l & (after[..., Col.HEL_LOC] != before[..., Col.HEL_LOC])
    return odd.sum().item(), new[odd].float().mean().item()


def test_literal_never_answers_a_no_to_its_request_with_a_location(
    study_task, study_simulator, study_opening
):
    env = _persona_env(study_task, study_simulator, study_opening, "literal", mode="none")
    n, share = _new_location_after_yes_no(env, _rollout(env, _random(env), 30))
    assert n > 300 and share < 0.05
    # the rational ELD (terse) answers such a "No" with what HEL lacks: often a location
    env = _persona_env(study_task, study_simulator, study_opening, "terse", mode="none")
    n, share = _new_location_after_yes_no(env, _rollout(env, _random(env), 30))
    assert n > 300 and share > 0.2


def test_literal_says_it_has_not_told_yet(study_task, study_simulator, study_opening):
    env = _persona_env(study_task, study_simulator, study_opening, "literal", mode="none")
    td = env.reset()
    silent = td["state"][:, Col.OT_GIVEN] == 0
    assert 0.2 < silent.float().mean() < 0.4  # p_open_silent = 0.3
    td.set("action", torch.full((512,), env.base_env.pair_index("verify_o")))
    nxt = env.step(td)["next"]
    s, move = nxt["state"], nxt["eld_move"]
    assert (move[silent, 0] == EldAction.give_ot).all()
    assert (move[silent, 1] == study_task.da_index("explain")).all()
    assert torch.equal(s[silent, Col.HEL_OT], s[silent, Col.TARGET])
