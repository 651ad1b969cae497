"""The user simulator: features, learning, determinism, checkpoints, config, Table 1."""

from __future__ import annotations

import dataclasses

import pytest
import torch
import yaml

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.corpus.schema import Move, Trial
from findrl.modules import (
    HEAD_NAMES,
    HO_CODE,
    Match,
    OtCode,
    PointingKind,
    Seen,
    SimulatorFeatures,
    UserSimulator,
    UserSimulatorConfig,
    examples_from_trials,
)
from findrl.paths import CONF_DIR
from findrl.task import EldAction, HelAction, HoAction, Speaker, task_from_dict
from findrl.trainers import (
    SimulatorTrainer,
    SimulatorTrainerConfig,
    configs_from_dict,
    trial_group,
    write_table1,
)

# Measured on generate_corpus(find_study, n_trials=300, seed=S) (450 trials with augmentation),
# trainer seed 0, for corpus seeds S = 0, 1, 2: overall 0.61 / 0.58 / 0.68, action 0.89 / 0.86 /
# 0.87, DA 0.69 / 0.67 / 0.74, state 0.83 / 0.85 / 0.88; the majority baseline is 0.16-0.21 /
# 0.34-0.36 / 0.24-0.31 / 0.53-0.58. The bounds sit below that range and each also demands a
# margin over the baseline computed in the test.
THRESHOLDS = {
    "overall_accuracy": 0.50,
    "action_accuracy": 0.80,
    "da_accuracy": 0.60,
    "state_accuracy": 0.78,
}
MARGIN_OVER_BASELINE = {
    "overall_accuracy": 0.20,
    "action_accuracy": 0.25,
    "da_accuracy": 0.20,
    "state_accuracy": 0.08,
}


@pytest.fixture(scope="module")
def trained(study_task) -> SimulatorTrainer:
    trials = generate_corpus(study_task, SyntheticCorpusConfig(n_trials=300, seed=0))
    trainer = SimulatorTrainer(study_task, trials)
    trainer.fit()
    return trainer


def _hand_trial() -> Trial:
    """ELD asks for the red cup (in the cabinet); HEL opens the drawer; ELD says "no, the
    cabinet"; HEL shows the red cup from the cabinet; ELD affirms."""

    def move(speaker: str, action: str, da: str, belief: tuple[int, int, int], **kw) -> Move:
        return Move(Speaker(speaker), text="x", da=da, action=action, belief=belief, **kw)

    return Trial(
        id="hand-0",
        task="find_study",
        placement={"red_cup": "cabinet", "green_ball": "drawer"},
        target="red_cup",
        eld_knows_location=False,
        moves=[
            move("ELD", "give_ot", "instruct", (1, 0, 0), ot="red_cup"),
            move(
                "HEL",
                "verify_l",
                "check",
                (1, 2, 0),
                l="drawer",
                pointing="drawer",
                ho_action=HoAction.open,
                ho_target="drawer",
            ),
            move("ELD", "negate", "reply_n", (1, 1, 0), l="cabinet", pointing="cabinet"),
            move(
                "HEL",
                "verify_o",
                "query_yn",
                (1, 1, 1),
                ot="red_cup",
                l="cabinet",
                o="red_cup",
                ho_action=HoAction.take_out_show,
                ho_target="red_cup",
            ),
            move("ELD", "affirm", "reply_y", (1, 1, 1)),
            move("HEL", "acknowledge", "acknowledge", (1, 1, 1)),  # unanswered: no example
        ],
    )


def test_feature_encoding_of_a_hand_built_trial(study_task):
    feats = SimulatorFeatures(study_task)
    ex = examples_from_trials([_hand_trial()], study_task)
    assert ex.batch_size[0] == 2
    da = study_task.da_index
    expected = [
        {
            "belief_ot": 1, "belief_l": 0, "belief_o": 0,
            "hel_action": HelAction.verify_l, "hel_da": da("check"),
            "pointing_kind": PointingKind.location,
            "pointing_match": Match.no_reference,  # ELD has named no location yet
            "ho_action": HO_CODE[HoAction.open], "ho_match": Match.no_reference,
            "hel_ot": OtCode.none, "loc_has_target": Seen.no, "shown_is_target": Seen.none,
            "eld_prev_action": EldAction.give_ot, "eld_prev_da": da("instruct"),
            "ot_given": 1, "l_given": 0,
        },
        {
            "belief_ot": 1, "belief_l": 1, "belief_o": 0,
            "hel_action": HelAction.verify_o, "hel_da": da("query_yn"),
            "pointing_kind": PointingKind.none, "pointing_match": Match.none,
            "ho_action": HO_CODE[HoAction.take_out_show], "ho_match": Match.same,
            "hel_ot": OtCode.target, "loc_has_target": Seen.yes, "shown_is_target": Seen.yes,
            "eld_prev_action": EldAction.negate, "eld_prev_da": da("reply_n"),
            "ot_given": 1, "l_given": 1,
        },
    ]  # fmt: skip
    for row, want in enumerate(expected):
        assert ex["codes"][row].tolist() == [int(want[n]) for n in feats.names]
        hot = ex["features"][row].nonzero().flatten().tolist()
        assert hot == sorted(feats.block_slice(n).start + int(v) for n, v in want.items())
    assert ex["features"].sum(-1).tolist() == [feats.n_blocks] * 2
    # targets: ELD's beliefs after its answer, its DA and action
    assert [ex[h][0].item() for h in HEAD_NAMES] == [
        1, 1, 0, da("reply_n"), EldAction.negate]  # fmt: skip
    assert [ex[h][1].item() for h in HEAD_NAMES] == [
        1, 1, 1, da("reply_y"), EldAction.affirm]  # fmt: skip
    # the named-code path gives the same vector; a code outside its block is refused
    named = {n: torch.tensor([int(expected[0][n])]) for n in feats.names}
    assert torch.equal(feats.encode(named)[0], ex["features"][0])
    bad = ex["codes"][:1].clone()
    bad[0, feats.names.index("ho_action")] = 5
    with pytest.raises(ValueError, match="ho_action"):
        feats.encode(bad)


def test_layout_is_task_size_independent_apart_from_the_tag_set(study_task, kitchen_task):
    a, b = SimulatorFeatures(study_task), SimulatorFeatures(kitchen_task)
    assert len(kitchen_task.locations) != len(study_task.locations)
    assert a.blocks == b.blocks  # same tag set, different rooms


def test_learns_the_synthetic_corpus_on_held_out_trials(trained):
    metrics, baseline = trained.test_metrics, trained.baseline()
    assert metrics is not None and metrics["n_examples"] > 300
    for key, bound in THRESHOLDS.items():
        assert metrics[key] >= bound, (key, metrics[key], bound)
        margin = metrics[key] - baseline[key]
        assert margin >= MARGIN_OVER_BASELINE[key], (key, metrics[key], baseline[key])
    assert trained.best_epoch is not None and len(trained.history) <= 100


def test_split_is_by_source_trial(trained):
    groups = [
        {trial_group(trained.trials[i]) for i in ix}
        for ix in (trained.train_trials, trained.val_trials, trained.test_trials)
    ]
    assert groups[0].isdisjoint(groups[1]) and groups[0].isdisjoint(groups[2])
    assert groups[1].isdisjoint(groups[2])
    assert any(trained.trials[i].augmented for i in trained.test_trials)


def test_seeded_training_repeats_exactly(study_task):
    trials = generate_corpus(study_task, SyntheticCorpusConfig(n_trials=40, seed=3))
    cfg = SimulatorTrainerConfig(max_epochs=3, seed=5)
    rng_before = torch.get_rng_state()
    states = []
    for seed in (5, 5, 6):
        trainer = SimulatorTrainer(study_task, trials, cfg=dataclasses.replace(cfg, seed=seed))
        trainer.fit()
        states.append(trainer.model.state_dict())
    assert torch.equal(torch.get_rng_state(), rng_before)  # the caller's RNG is untouched
    assert states[0].keys() == states[1].keys()
    assert all(torch.equal(states[0][k], states[1][k]) for k in states[0])
    assert not all(torch.equal(states[0][k], states[2][k]) for k in states[0])


def test_checkpoint_round_trip(trained, study_task, tmp_path):
    path = trained.save_checkpoint(tmp_path / "sim.pt")
    assert not list(tmp_path.glob(".*.tmp"))  # atomic: no temporary file left behind
    loaded = UserSimulator.load_checkpoint(path, study_task, UserSimulatorConfig())
    x = trained.test_examples["features"]
    trained.model.eval()
    with torch.no_grad():
        a, b = trained.model(x), loaded(x)
    assert all(torch.equal(a[h], b[h]) for h in HEAD_NAMES)
    g1, g2 = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
    pa = trained.model.predict(x, sample=True, generator=g1)
    pb = loaded.predict(x, sample=True, generator=g2)
    assert all(torch.equal(pa[h], pb[h]) for h in HEAD_NAMES)
    ck = torch.load(path, weights_only=True)
    assert ck["task"]["name"] == "find_study" and ck["feature_dim"] == trained.features.dim


def test_mismatched_checkpoint_names_the_difference(trained, study_task, kitchen_task, tmp_path):
    path = trained.save_checkpoint(tmp_path / "sim.pt")
    with pytest.raises(ValueError, match="task name: checkpoint 'find_study', given 'kitchen'"):
        UserSimulator.load_checkpoint(path, kitchen_task)
    with pytest.raises(ValueError, match=r"config field hidden_sizes: checkpoint \(128, 128\)"):
        UserSimulator.load_checkpoint(path, study_task, UserSimulatorConfig(hidden_sizes=(64, 64)))
    with pytest.raises(ValueError, match="config field dropout"):
        UserSimulator.load_checkpoint(path, study_task, UserSimulatorConfig(dropout=0.1))
    # the same task name with one more dialogue act: feature dim and the DA head differ
    raw = yaml.safe_load((CONF_DIR / "task" / "find_study.yaml").read_text())
    raw["dialogue_acts"].append("backchannel")
    bigger = task_from_dict(raw)
    with pytest.raises(ValueError) as err:
        UserSimulator.load_checkpoint(path, bigger)
    msg = str(err.value)
    assert "feature dim: checkpoint 83, given 85" in msg
    assert "head 'da' size: checkpoint 14, given 15" in msg
    assert "task n_dialogue_acts" in msg and "task name" not in msg


def test_batch_of_8192_runs_forward(study_task):
    feats = SimulatorFeatures(study_task)
    sim = UserSimulator(feats)
    g = torch.Generator().manual_seed(0)
    codes = torch.stack([torch.randint(0, s, (8192,), generator=g) for _, s in feats.blocks], -1)
    x = feats.encode(codes)
    out = sim(x)
    assert {h: tuple(v.shape) for h, v in out.items()} == {
        h: (8192, sim.head_sizes[h]) for h in HEAD_NAMES
    }
    assert all(torch.isfinite(v).all() for v in out.values())
    greedy = sim.predict(x, sample=False)
    drawn = sim.predict(x, sample=True, generator=torch.Generator().manual_seed(1))
    again = sim.predict(x, sample=True, generator=torch.Generator().manual_seed(1))
    for h in HEAD_NAMES:
        assert greedy[h].shape == (8192,) and int(drawn[h].max()) < sim.head_sizes[h]
        assert torch.equal(drawn[h], again[h])
    assert not all(torch.equal(greedy[h], drawn[h]) for h in HEAD_NAMES)


def test_configs_from_dict_rejects_unknown_keys():
    model, trainer = configs_from_dict({"model": {"dropout": 0.1}, "trainer": {"lr": 0.01}})
    assert model == UserSimulatorConfig(dropout=0.1) and trainer == SimulatorTrainerConfig(lr=0.01)
    with pytest.raises(ValueError, match=r"simulator\.trainer\.lrate: unknown key"):
        configs_from_dict({"trainer": {"lrate": 0.1}})


def test_table1_markdown(tmp_path):
    m = {
        "overall_accuracy": 0.5, "action_accuracy": 0.75, "da_accuracy": 0.7,
        "state_accuracy": 0.9, "state_ot_accuracy": 0.95, "state_l_accuracy": 0.925,
        "state_o_accuracy": 1.0, "n_examples": 10.0,
    }  # fmt: skip
    path = write_table1(m, tmp_path / "table1.md", baseline=m)
    text = path.read_text()
    assert "| Overall | Action | DA | State |" in text
    row = "| user simulator | 50.00% | 75.00% | 70.00% | 90.00% | 95.00% | 92.50% | 100.00% |"
    assert row in text
    assert "majority baseline" in text and "Test examples: 10." in text
