"""Perception-calibrated errors: the profile format, the PerceptionErrors transform, the config,
the calibration command."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from findrl.cli import calibrate_errors
from findrl.cli.calibrate_errors import GoldInput, Tally, read_annotated
from findrl.config import compose, group
from findrl.envs import Col, FindEnvConfig
from findrl.envs.make import ErrorConfig, ErrorKind, PreconditionConfig, build_env
from findrl.envs.perception_errors import (
    Confusion,
    HeardMoves,
    PerceptionErrorProfile,
    PerceptionErrors,
    PointingErrors,
    ProfileError,
    ProfileSource,
    SlotErrors,
    SourceKind,
    builtin_profile,
    eld_moves,
    load_profile,
)
from findrl.interaction.perceive import VERIFICATIONS
from findrl.interaction.session import Heard
from findrl.policies import RandomPolicy
from findrl.task import EldAction, HelAction, load_task

from .conftest import make_env

#: sha256 of a seeded rollout of the default path (error injection, no PerceptionErrors), per
#: observation, measured on the code before FindEnv had its perception hook (commit 2c5d6f8):
#: the hook leaves the default path bit-identical. Taken on the shipped simulator
#: (tests/data/find_study_simulator.pt; one trained in the session differs between CPUs) with
#: 472596f's env, whose digests equal 2c5d6f8's on one saved simulator.
DEFAULT_PATH_DIGEST = {
    "paper": "0d2bc15ab2a9fa73e9c2c1ec0fa2cd944a5f89bab4a76bf2cb7a5cd63f3be36e",
    "realistic": "1e82952e9b323a4c358698ee55426dd99bf3dc5ebaa71f6fb20334086f0f596f",
}


def _digest(td) -> str:
    h = hashlib.sha256()
    for k in ("state", "observation", "eld_move", "hel_state", "reward", "done", "action_mask"):
        h.update(td["next", k].contiguous().numpy().tobytes())
    return h.hexdigest()


def noisy_profile(task, *, sub=0.2, lost=0.1, wrong=0.1, missed=0.2) -> PerceptionErrorProfile:
    """A profile with large errors: each ELD move heard as said 60% of the time, else as the
    next move in the list (30%) or as nothing (10%); O_T and L substituted / lost at ``sub`` /
    ``lost`` of the carried ones; gestures wrong / missed at ``wrong`` / ``missed``."""
    moves = eld_moves(task)
    n, k = len(moves), len(task.dialogue_acts)
    none = moves.index(("none", "none"))
    counts = [[0] * n for _ in range(n)]
    for i in range(n):
        counts[i][i] += 60
        counts[i][(i + 1) % n] += 30
        counts[i][none] += 10
    da = [[90 if i == j else (10 if j == (i + 1) % k else 0) for j in range(k)] for i in range(k)]
    src = ("generator",)

    def slot(n_=1000, carried=900):
        s, d = round(sub * carried), round(lost * carried)
        return SlotErrors(n_, carried, s, n_ - carried + d, src)

    return PerceptionErrorProfile(
        task=task.name,
        channel="text",
        dialogue_acts=task.dialogue_acts,
        eld_moves=moves,
        da_confusion=Confusion(tuple(map(tuple, da)), src),
        move_confusion=Confusion(tuple(map(tuple, counts)), src),
        slots={"ot": slot(), "l": slot()},
        pointing=PointingErrors(1000, round(1000 * wrong), round(1000 * missed), ("gestures",)),
        sources={
            "generator": ProfileSource(SourceKind.generated, 100, "test"),
            "gestures": ProfileSource(SourceKind.gestures, 1000, "test"),
        },
        command="test",
    )


def identity_profile(task) -> PerceptionErrorProfile:
    p = noisy_profile(task)
    n = len(p.eld_moves)
    eye = tuple(tuple(10 if i == j else 0 for j in range(n)) for i in range(n))
    src = ("generator",)
    return PerceptionErrorProfile(
        **{
            **p.__dict__,
            "move_confusion": Confusion(eye, src),
            "slots": {k: SlotErrors(100, 100, 0, 0, src) for k in ("ot", "l")},
            "pointing": PointingErrors(100, 0, 0, ("gestures",)),
        }
    )


def perception_env(task, sim, opening, profile, *, batch=64, obs="paper", seed=0, mode="penalty"):
    from torchrl.envs import Compose

    from findrl.envs import FindEnv
    from findrl.envs.transforms import FindTransformedEnv, PreconditionPenalty

    base = FindEnv(FindEnvConfig(batch_size=batch, observation=obs), sim, task, opening, seed=seed)
    ts = [PerceptionErrors(profile)]
    if mode == "penalty":
        ts.append(PreconditionPenalty(50.0))
    else:
        from torchrl.envs import ActionMask

        ts.append(ActionMask())
    return FindTransformedEnv(base, Compose(*ts))


# -- the profile file ---------------------------------------------------------------
def test_profile_round_trips_through_a_file(study_task, tmp_path):
    p = noisy_profile(study_task)
    path = p.save(tmp_path / "p.json")
    q = load_profile(path, study_task)
    assert q == p
    assert q.to_dict() == p.to_dict()
    assert q.origin == str(path)
    assert q.summary()["perception/ot_substitution"] == pytest.approx(180 / 1000)
    assert q.slots["ot"].given_carried() == pytest.approx((0.2, 0.1))


@pytest.mark.parametrize("task_name", ["find_study", "kitchen"])
@pytest.mark.parametrize("channel", ["text", "wav"])
def test_shipped_profiles_load_and_were_measured(task_name, channel):
    task = load_task(task_name)
    p = builtin_profile(channel, task)
    assert p.task == task_name
    assert p.channel == channel
    assert p.command.startswith("python -m findrl.calibrate_errors")
    assert p.sources["generator"].kind is SourceKind.generated
    assert p.move_confusion.n >= 100 and p.pointing.n >= 300
    for v in p.summary().values():
        assert 0.0 <= v <= 1.0
    assert p.da_confusion.accuracy() > 0.5


def _write(tmp_path, raw, text=None):
    path = tmp_path / "bad.json"
    path.write_text(text if text is not None else json.dumps(raw))
    return path


@pytest.mark.parametrize(
    ("edit", "field", "value"),
    [
        (lambda d: d.update(format="other"), "format", "'other'"),
        (lambda d: d.update(version=7), "version", "7"),
        (lambda d: d.pop("pointing"), "pointing", "None"),
        (lambda d: d["slots"]["ot"].update(substituted=-1), "slots.ot.substituted", "-1"),
        (lambda d: d["slots"]["l"].update(substituted=10**6), "slots.l.substituted", "1000000"),
        (lambda d: d["move_confusion"]["counts"][2].pop(), "move_confusion.counts[2]", "["),
        (
            lambda d: d["da_confusion"].update(sources=["nowhere"]),
            "da_confusion.sources[0]",
            "'nowhere'",
        ),
        (
            lambda d: d["eld_moves"].__setitem__(1, ["fly", "none"]),
            "eld_moves[1]",
            "['fly', 'none']",
        ),
        (
            lambda d: d["sources"]["generator"].update(kind="guess"),
            "sources.generator.kind",
            "'guess'",
        ),
        (lambda d: d["pointing"].update(missed=990), "pointing.missed", "990"),
    ],
)
def test_a_bad_profile_names_the_file_the_field_and_the_value(
    study_task, tmp_path, edit, field, value
):
    raw = noisy_profile(study_task).to_dict()
    edit(raw)
    path = _write(tmp_path, raw)
    with pytest.raises(ProfileError) as e:
        load_profile(path, study_task)
    msg = str(e.value)
    assert msg.startswith(f"{path}: field '{field}' = {value}"), msg


def test_a_profile_of_another_task_or_not_json_is_refused(study_task, kitchen_task, tmp_path):
    path = noisy_profile(study_task).save(tmp_path / "study.json")
    with pytest.raises(
        ProfileError, match=r"field 'task' = 'find_study': the env's task is 'kitchen'"
    ):
        load_profile(path, kitchen_task)
    bad = _write(tmp_path, None, text='{"format": \n oops')
    with pytest.raises(ProfileError, match=r"bad.json: line 2: not JSON"):
        load_profile(bad)
    with pytest.raises(ProfileError, match="cannot read"):
        load_profile(tmp_path / "missing.json")


# -- the transform ---------------------------------------------------------------
def _eld_rows(td, n_da: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(said, heard) ELD move (``action * n_da + DA``) of every step of a rollout."""
    s, heard = td["next", "state"], td["next", "eld_move"]
    said = s[..., Col.ELD_ACTION].long() * n_da + s[..., Col.ELD_DA].long()
    return said.reshape(-1), (heard[..., 0] * n_da + heard[..., 1]).reshape(-1)


def test_heard_moves_match_the_profiles_confusion(study_task, study_simulator, study_opening):
    profile = noisy_profile(study_task)
    env = perception_env(study_task, study_simulator, study_opening, profile, batch=1024)
    td = env.rollout(40, RandomPolicy(env.base_env.n_pairs, seed=1), break_when_any_done=False)
    n_da = len(study_task.dialogue_acts)
    said, heard = _eld_rows(td, n_da)
    expected = HeardMoves(profile, study_task)
    # the expected row of each said move (the gesture row: the pointing figures)
    moves = eld_moves(study_task)
    ids = [int(EldAction[a]) * n_da + study_task.da_index(d) for a, d in moves]
    prob = profile.move_confusion.probabilities()
    checked = 0
    for i, s in enumerate(ids):
        rows = said == s
        if rows.sum() < 800:
            continue
        got = torch.bincount(heard[rows], minlength=len(EldAction) * n_da).double() / rows.sum()
        if s == expected.gesture_id:
            want = torch.zeros_like(got)
            want[s], want[int(EldAction.none) * n_da] = 0.8, 0.2
        else:
            want = torch.zeros_like(got)
            want[torch.tensor(ids)] = prob[i]
        assert (got - want).abs().max() < 0.04, (moves[i], got[got > 0], want[want > 0])
        checked += 1
    assert checked >= 5


def test_slots_are_substituted_and_deleted_at_the_profiles_rates(
    study_task, study_simulator, study_opening
):
    profile = noisy_profile(study_task)
    env = perception_env(study_task, study_simulator, study_opening, profile, batch=2048)
    td = env.rollout(52, RandomPolicy(env.base_env.n_pairs, seed=2), break_when_any_done=False)
    before, after = td["state"], td["next", "state"]
    action = after[..., Col.ELD_ACTION].long()
    da = after[..., Col.ELD_DA].long()
    heard_action = td["next", "eld_move"][..., 0]
    gives_ot = (action == EldAction.give_ot) | (action == EldAction.give_ot_l)
    # HEL's O_T before ELD's move: after HEL's move (a request_ot clears it), so look at rows
    # where HEL had none and did not just ask (then "before" is HEL's value as ELD spoke)
    rows = gives_ot & (before[..., Col.HEL_OT] < 0)
    new = after[..., Col.HEL_OT][rows]
    carried = ((heard_action == EldAction.give_ot) | (heard_action == EldAction.give_ot_l))[rows]
    target = after[..., Col.TARGET][rows]
    n = rows.sum().item()
    assert n > 3000
    deleted = (new < 0).double().mean().item()
    substituted = ((new >= 0) & (new != target)).double().mean().item()
    p_carried = carried.double().mean().item()
    assert substituted == pytest.approx(0.2 * p_carried, abs=0.03)
    assert deleted == pytest.approx(1 - p_carried + 0.1 * p_carried, abs=0.03)
    # a gesture alone: L wrong at 0.1 of the gestures, lost at 0.2
    gesture = (action == EldAction.give_l) & (da == study_task.da_index("none"))
    # ... where HEL did not look somewhere (verify_l / verify_o pick a location of their own)
    hel_act = env.base_env.pairs_of_action()[td["action"]]
    looked = (hel_act == HelAction.verify_l) | (hel_act == HelAction.verify_o)
    rows = gesture & (before[..., Col.HEL_LOC] < 0) & ~looked
    new_l = after[..., Col.HEL_LOC][rows]
    intended = after[..., Col.INTENDED][rows]
    assert rows.sum() > 300
    assert (new_l < 0).double().mean().item() == pytest.approx(0.2, abs=0.05)
    wrong = ((new_l >= 0) & (new_l != intended)).double().mean().item()
    assert wrong == pytest.approx(0.1, abs=0.05)


def test_a_perfect_profile_hears_every_move_as_said(study_task, study_simulator, study_opening):
    env = perception_env(study_task, study_simulator, study_opening, identity_profile(study_task))
    td = env.rollout(30, RandomPolicy(env.base_env.n_pairs, seed=3), break_when_any_done=False)
    s = td["next", "state"]
    said = torch.stack([s[..., Col.ELD_ACTION], s[..., Col.ELD_DA]], -1).long()
    assert torch.equal(said, td["next", "eld_move"])
    assert torch.equal(td["state"][:, 0, Col.ELD_ACTION].long(), td["eld_move"][:, 0, 0])
    # with nothing misheard HEL's O_T, once given and not asked again, is ELD's target
    hel_ot, target = s[..., Col.HEL_OT], s[..., Col.TARGET]
    assert ((hel_ot < 0) | (hel_ot == target)).all()


def test_perception_errors_are_seeded(study_task, study_simulator, study_opening):
    def run(seed):
        env = perception_env(
            study_task, study_simulator, study_opening, noisy_profile(study_task), seed=seed
        )
        return env.rollout(
            25, RandomPolicy(env.base_env.n_pairs, seed=seed), break_when_any_done=False
        )

    a, b, c = run(4), run(4), run(5)
    assert (a == b).all()
    assert not torch.equal(a["next", "eld_move"], c["next", "eld_move"])


@pytest.mark.parametrize(("obs", "mode"), [("paper", "penalty"), ("realistic", "mask")])
def test_perception_env_passes_check_env_specs(
    study_task, study_simulator, study_opening, obs, mode
):
    env = perception_env(
        study_task,
        study_simulator,
        study_opening,
        noisy_profile(study_task),
        batch=6,
        obs=obs,
        mode=mode,
    )
    check_env_specs(env, seed=0)


def test_partial_resets_hear_the_opening_through_the_profile(
    study_task, study_simulator, study_opening
):
    env = perception_env(
        study_task, study_simulator, study_opening, noisy_profile(study_task), batch=512
    )
    td = env.reset()
    reset = torch.zeros(512, 1, dtype=torch.bool)
    reset[::2] = True
    td.set("_reset", reset)
    out = env.reset(td)
    s = out["state"]
    said = torch.stack([s[:, Col.ELD_ACTION], s[:, Col.ELD_DA]], -1).long()
    differs = (said != out["eld_move"]).any(-1)
    assert differs[::2].float().mean() > 0.2  # the reset rows: misheard at the profile's rate
    assert torch.equal(out["eld_move"][1::2], td["eld_move"][1::2])  # the others kept


@pytest.mark.parametrize("obs", ["paper", "realistic"])
def test_default_path_is_bit_identical(study_task, saved_study_simulator, study_opening, obs):
    env = make_env(study_task, saved_study_simulator, study_opening, batch=64, obs=obs, seed=5)
    td = env.rollout(40, RandomPolicy(env.base_env.n_pairs, seed=5), break_when_any_done=False)
    assert _digest(td) == DEFAULT_PATH_DIGEST[obs]


# -- config and build ---------------------------------------------------------------
def test_error_perception_composes_and_builds(study_task, study_simulator, study_opening):
    cfg = compose(["error=perception", "error.profile=wav"])
    err = group(cfg, "error")
    assert err.kind is ErrorKind.perception and err.profile == "wav"
    env = build_env(
        study_task,
        study_simulator,
        study_opening,
        FindEnvConfig(batch_size=4),
        err,
        PreconditionConfig(),
    )
    assert isinstance(env.transform[0], PerceptionErrors)
    assert env.transform[0].profile.channel == "wav"
    check_env_specs(env, seed=0)
    assert group(compose([]), "error").kind is ErrorKind.flip  # the paper's stays the default


def test_a_bad_error_profile_fails_when_the_group_is_built(tmp_path):
    with pytest.raises(ValueError, match=r"error.profile = 'speech': expected text or wav"):
        group(compose(["error=perception", "error.profile=speech"]), "error")
    with pytest.raises(ValueError, match=r"error.kind = 'loud': allowed: flip, perception"):
        ErrorConfig(kind="loud")


def test_experiment_dqn_perception_uses_perception_errors_and_the_realistic_observation(tmp_path):
    from findrl.cli import train

    from .test_pipeline import SMALL

    cfg = compose(["+experiment=dqn_perception"])
    assert cfg.error.kind == "perception" and cfg.env.observation == "realistic"
    assert cfg.agent.kind == "dqn" and cfg.agent.warm_start
    # its baselines (nothing to train): fast; the whole pipeline is the slow test below
    results = train.run(
        compose(["+experiment=dqn_perception", "agent.kind=hbatn", *SMALL]), tmp_path
    )
    assert list(results) == ["hbatn", "expert", "random"]
    assert results["hbatn"].success_rate > results["random"].success_rate


@pytest.mark.slow
def test_experiment_dqn_perception_trains(tmp_path):
    from findrl.cli import train

    from .test_pipeline import SMALL

    results = train.run(compose(["+experiment=dqn_perception", *SMALL]), tmp_path)
    assert list(results) == ["dqn", "hbatn", "expert", "random"]
    assert (tmp_path / "best.pt").exists()


# -- the calibration command ---------------------------------------------------------------
def test_tally_counts_substitutions_and_deletions(study_task):
    t = Tally(study_task)
    g = GoldInput("the red mug", "instruct", "give_ot", "red_cup", None)
    t.add(g, Heard("the red mug", "instruct", "give_ot", ot="red_cup"), "instruct")
    t.add(g, Heard("the red ball", "instruct", "give_ot", ot="red_ball"), "instruct")
    t.add(g, Heard("", "none", "none"), "none")
    assert t.slots["ot"].tolist() == [3, 2, 1, 1]
    moves = eld_moves(study_task)
    said = moves.index(("give_ot", "instruct"))
    assert t.move[said, said] == 2 and t.move[said, moves.index(("none", "none"))] == 1
    das = study_task.dialogue_acts
    assert t.da[das.index("instruct"), das.index("none")] == 1


def test_annotated_tsv_is_read_and_a_bad_line_is_named(study_task, tmp_path):
    ok = tmp_path / "ok.tsv"
    ok.write_text(
        "text\tda\taction\tobject\tlocation\tafter\n"
        "I want the green ball\tinstruct\tgive_ot\tgreen_ball\t\trequest_ot\n"
        "yes that's it\treply_y\taffirm\t\t\tverify_o\n"
    )
    got = read_annotated(ok, study_task)
    assert [(g.action, g.ot) for g in got] == [("give_ot", "green_ball"), ("affirm", None)]
    assert [g.after[0] for g in got] == ["request_ot", "verify_o"]  # HEL's move before it
    bad = tmp_path / "after.tsv"
    bad.write_text("text\tda\taction\tobject\tlocation\tafter\nyes\treply_y\taffirm\t\t\tdance\n")
    with pytest.raises(ValueError, match=r"after.tsv:2: column 'after' = 'dance': allowed"):
        read_annotated(bad, study_task)
    bad = tmp_path / "bad.tsv"
    bad.write_text("text\tda\taction\tobject\tlocation\nhi\tinstruct\tgive_ot\tpurple_cup\t\n")
    with pytest.raises(ValueError, match=r"bad.tsv:2: column 'object' = 'purple_cup': allowed"):
        read_annotated(bad, study_task)
    bad.write_text("text\tda\taction\nhi\tinstruct\tgive_ot\n")
    with pytest.raises(
        ValueError, match=r"bad.tsv:1: header .* missing column\(s\) object, location"
    ):
        read_annotated(bad, study_task)


def test_held_out_inputs_are_perceived_after_hels_previous_move(study_task):
    # perception takes an acceptance only right after HEL's verification: the scorer gives it
    # the move before each input, as a session does (else every "yes" reads as "okay")
    inputs = calibrate_errors.held_out_inputs(study_task, 8, 1000)
    affirms = [g for g in inputs if g.action == "affirm"]
    assert affirms and all(g.after[0] in VERIFICATIONS for g in affirms)
    assert inputs[0].after is None  # a trial's first move follows nothing

    class Seen:
        classifier = None

        def __init__(self):
            self.last = []

        def perceive(self, line, tracker):
            self.last.append(None if tracker.last_hel is None else tracker.last_hel.action)
            return Heard(line, "none", "none")

    seen = Seen()
    scorer = calibrate_errors.Scorer(seen, study_task, None)
    for g in inputs[:20]:
        scorer.heard(dataclasses.replace(g, text=""))
    assert seen.last == [None if g.after is None else g.after[0] for g in inputs[:20]]


def test_calibrate_errors_measures_a_loadable_profile(study_task, study_da_folder, tmp_path):
    tsv = tmp_path / "a.tsv"
    tsv.write_text(
        "text\tda\taction\tobject\tlocation\n"
        "the yellow cup please\tinstruct\tgive_ot\tyellow_cup\t\n"
        "it's in the drawer\tinstruct\tgive_l\t\tdrawer\n"
    )
    out = tmp_path / "profile.json"
    calibrate_errors.run(
        [
            f"out={out}",
            f"annotated={tsv}",
            "held_out_trials=3",
            "gestures=5",
            f"perception.da_checkpoint={study_da_folder}",
            "trainer.threads=1",
        ]
    )
    p = load_profile(out, study_task)
    assert set(p.sources) == {"generator", "annotated", "gestures"}
    assert p.sources["annotated"].n_moves == 2
    assert p.pointing.n == 5 * len(study_task.locations)
    assert p.move_confusion.n == sum(s.n_moves for k, s in p.sources.items() if k != "gestures")
    assert "held_out_trials=3" in p.command


def test_calibrate_errors_refuses_the_training_seed_for_held_out_inputs(tmp_path):
    with pytest.raises(SystemExit, match="held_out_seed=0"):
        calibrate_errors.run([f"out={tmp_path / 'p.json'}", "held_out_seed=0"])
    with pytest.raises(SystemExit, match="out=PATH is required"):
        calibrate_errors.run([])


def test_a_task_without_a_shipped_profile_is_told_how_to_measure_one(study_task):
    with pytest.raises(ProfileError, match=r"ships no text profile for task 'nowhere'.*calibrate"):
        builtin_profile("text", "nowhere")


@pytest.mark.parametrize("name", ["terse", "impatient"])
def test_a_persona_is_heard_through_the_profile(study_task, study_simulator, study_opening, name):
    from findrl.participants import persona

    env = build_env(
        study_task,
        study_simulator,
        study_opening,
        FindEnvConfig(batch_size=256),
        ErrorConfig(kind="perception", profile="wav"),
        PreconditionConfig(),
        participant=persona(name),
        seed=0,
    )
    check_env_specs(env, seed=0)
    td = env.rollout(12, RandomPolicy(env.base_env.n_pairs, seed=0), break_when_any_done=False)
    said = td["next", "state"][..., Col.ELD_ACTION : Col.ELD_DA + 1].long()
    heard = td["next", "eld_move"]
    differ = (said != heard).any(-1).float().mean().item()
    assert 0.05 < differ < 0.6  # the wav profile hears some moves otherwise, most as said
