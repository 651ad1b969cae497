"""``python -m findrl.user_study +policy=PATH|hbatn``: the paper's user study, virtual participants.

Each participant is a :class:`~findrl.interaction.virtual.VirtualParticipant` with its own seed
(``study.seed + i``), its own room and its persona (``study.personas``: by default the corpus'
ELD and every held-out persona of :mod:`findrl.participants.personas`, participant i the i-th
mod their number; ``study.personas=[corpus]`` the corpus' ELD alone), in a full interactive
session (perception with the DA classifier, the action extractor, pointing recognition and,
with ``perception=wav``, speech recognition of the participant's synthetic voice,
``study.voices``: by default the speech bench's five, espeak-ng's and flite's, the held-out
``flite:slt`` among them, participant i the i-th mod their number; the policy as HEL; execution
without speech or robot). The measures are the paper's Table "Results of the preliminary user study"
(:mod:`findrl.interaction.study`). Writes into the run folder ``user_study.md`` /
``user_study.json`` and, per participant, ``participants/pNN/session.jsonl`` (the corpus
schema), ``gold.json`` (the participant's record) and ``wav/`` (channel wav)::

    python -m findrl.user_study +policy=hbatn study.participants=12 study.trials=6
    python -m findrl.user_study +policy=hbatn 'study.personas=[corpus]'   # the corpus' ELD only
    python -m findrl.user_study +policy=/tmp/dqnrun/best.pt perception=wav study.participants=2
    python -m findrl.user_study +policy=hbatn perception=wav 'study.voices=[en-us]'  # one voice
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from findrl.cli.entry import hydra_entry
from findrl.config import group, register_schemas
from findrl.corpus.io import load_trials
from findrl.corpus.source import build_corpus
from findrl.execution.robot import RobotConfig, make_robot
from findrl.execution.synthesis import SilentSpeech
from findrl.execution.text_generator import TextGenerator
from findrl.interaction.assemble import build_perception, session_policy
from findrl.interaction.execute import MoveExecutor
from findrl.interaction.perceive import Perception
from findrl.interaction.session import InteractionConfig, InteractiveSession
from findrl.interaction.study import (
    CORPUS_PARTICIPANT,
    StudyConfig,
    StudyCounts,
    UserStudyReport,
    measure_session,
)
from findrl.interaction.virtual import Channel, VirtualParticipant
from findrl.participants.personas import persona
from findrl.paths import CONF_DIR
from findrl.task import task_from_dict
from findrl.utils.progress import progress_iter

log = logging.getLogger("findrl.user_study")


register_schemas()


def run(cfg: DictConfig, out: Path) -> UserStudyReport:
    """Every participant's session, then the table (also written into ``out``)."""
    torch.set_num_threads(1)
    study: StudyConfig = OmegaConf.to_object(cfg.study)  # type: ignore[assignment]
    task = task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), source="task")
    corpus = group(cfg, "corpus")
    trials = build_corpus(task, corpus)
    spec, policy = session_policy(cfg, task, trials)
    pcfg = group(cfg, "perception")
    channel = str(pcfg.speech.channel)
    if channel not in (c.value for c in Channel):
        raise ValueError(
            f"perception.speech.channel = {channel!r}: a virtual participant speaks through "
            f"{', '.join(c.value for c in Channel)}"
        )
    base = build_perception(task, trials, corpus, pcfg)
    icfg: InteractionConfig = group(cfg, "interaction")
    text = TextGenerator.from_config(task, group(cfg, "execution").text)
    robot = make_robot(task, RobotConfig())  # the log of physical moves; no simulator
    total = StudyCounts()
    # in the study's order, each persona once
    by_persona = {name: StudyCounts() for name in dict.fromkeys(study.personas)}
    speaks = channel == Channel.wav
    by_voice: dict[str, StudyCounts] = {}
    start = time.perf_counter()
    for i in progress_iter(range(study.participants), "user study", "participant"):
        name = f"p{i:02d}"
        folder = out / "participants" / name
        folder.mkdir(parents=True, exist_ok=True)
        seed = study.seed + i
        who = study.persona_of(i)
        pc = dataclasses.replace(study.participant, channel=Channel(channel))
        if speaks:
            pc = dataclasses.replace(pc, voice=study.voice_of(i))
        vp = VirtualParticipant(
            task,
            pc,
            seed=seed,
            placement=None if study.own_room else (icfg.placement or None),
            wav_dir=folder / "wav",
            name=name,
            persona=None if who == CORPUS_PARTICIPANT else persona(who),
        )
        perception = Perception(
            task,
            base.classifier,
            base.extractor,
            base.pointing,
            dataclasses.replace(base.cfg, seed=seed),
            vocabulary=base.known,
            recognizer=base.recognizer,
        )
        session_cfg = dataclasses.replace(
            icfg,
            trials=study.trials,
            survey=False,
            ask_target=True,
            participant=name,
            placement=vp.placement,
        )
        session = InteractiveSession(
            task,
            policy,
            vp.wrap(perception, base.extractor),
            MoveExecutor(task, text, SilentSpeech(), robot),
            vp,
            folder / "session.jsonl",
            session_cfg,
            seed=seed,
            on_move=vp.on_move,
        )
        result = session.run()
        vp.record.save(folder / "gold.json")
        logged = load_trials(folder / "session.jsonl", task) if session.log.trials else []
        counts = measure_session(task, logged, vp.record, max_turns=icfg.max_turns)
        total.add(counts)
        by_persona[who].add(counts)
        if speaks:
            by_voice.setdefault(vp.record.voice, StudyCounts()).add(counts)
        if len(result.trials) < study.trials:
            log.warning("%s: the session stopped after %d trials", name, len(result.trials))
        m = UserStudyReport(spec, channel, total).measures()
        elapsed = time.perf_counter() - start
        log.info(
            "participant %d/%d (%s%s): %d trials, %d inputs in %.1f s (%.2f inputs/s); so far "
            "success %.0f%%, non-eligible %.1f%%, SSRE %.1f%%, wrong DA %.1f%% (single label "
            "%.1f%%), policy acc. %.1f%%",
            i + 1,
            study.participants,
            who,
            f", {vp.record.voice}" if speaks else "",
            counts.trials,
            counts.inputs,
            elapsed,
            total.inputs / max(elapsed, 1e-9),
            100 * (m["success_rate"] or 0),
            100 * (m["non_eligible"] or 0),
            100 * (m["ssre"] or 0),
            100 * (m["wrong_da"] or 0),
            100 * (m["wrong_da_single_label"] or 0),
            100 * (m["policy_accuracy"] or 0),
        )
    report = UserStudyReport(
        spec,
        channel,
        total,
        seconds=time.perf_counter() - start,
        by_persona={k: v for k, v in by_persona.items() if v.participants},
        by_voice=by_voice,
    )
    report.to_json(out / "user_study.json")
    report.to_markdown(out / "user_study.md")
    log.info("user study written to %s:\n%s", out, report.to_markdown())
    return report


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
@hydra_entry("findrl.user_study")
def main(cfg: DictConfig, out: Path) -> None:
    run(cfg, out)


__all__ = ["StudyConfig", "main", "run"]

if __name__ == "__main__":
    main()
