"""``python -m findrl.calibrate_errors``: measure the robot's perception errors into a profile.

    python -m findrl.calibrate_errors [perception=text|wav] out=PATH [annotated=TSV]
        [held_out_seed=1000] [held_out_trials=100] [speech_moves=150] [gestures=200]
        [seed=0] [OTHER HYDRA OVERRIDES...]

The perception stack is the one a session uses (:func:`findrl.interaction.assemble.build_perception`
from the composed ``perception`` group: the DA classifier trained on the run's corpus, the
action extractor with its phonetic dictionary, the pointing recogniser; for ``perception=wav``
the speech recogniser). It is scored on inputs whose truth is known and that it was not
trained on:

* ``generator``: every ELD move of ``held_out_trials`` trials of the synthetic generator with
  another seed (``held_out_seed``; the classifier and the language model learnt from the
  corpus' seed), not augmented. Labelled ``generated`` in the profile: the same grammar wrote
  them, so they are easier than a person's words. A move's words are typed (``text``) or
  spoken by espeak-ng into a WAV file (``wav``, at most ``speech_moves`` of them, drawn with
  ``seed``: recognition is slow); its gesture (``<point L>``) goes through the noisy gesture
  model as in a session.
* ``annotated`` (with ``annotated=TSV``): utterances written apart from the generator, a TSV
  with a header and the columns ``text``, ``da``, ``action``, ``object``, ``location``
  (``after``, HEL's action the utterance answers, is given to perception as HEL's previous
  move; other columns are read but not used);
  an empty cell is no value.
* ``gestures``: ``gestures`` pointing gestures at each location through the noisy gesture model
  (``perception.gesture``) and the pointing recogniser.

Prints the profile's figures (per source and pooled) and writes the pooled profile to ``out``
(:class:`~findrl.envs.perception_errors.PerceptionErrorProfile`; ``error=perception
error.profile=PATH`` trains and evaluates under it).
"""

from __future__ import annotations

import csv
import logging
import random
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from findrl.config import compose, group
from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.corpus.schema import Trial
from findrl.corpus.source import CorpusSource, build_corpus
from findrl.envs.perception_errors import (
    Confusion,
    PerceptionErrorProfile,
    PointingErrors,
    ProfileSource,
    SlotErrors,
    SourceKind,
    eld_moves,
    profile_table,
)
from findrl.interaction.assemble import build_perception
from findrl.interaction.perceive import Perception
from findrl.interaction.session import Heard
from findrl.interaction.tracker import HelMoveResult, TrialTracker
from findrl.perception.pointing import synthetic_pointing
from findrl.task import FindTask, Speaker, task_from_dict

log = logging.getLogger("findrl.calibrate_errors")

#: This command's own options (``key=value``) and their defaults; the rest are Hydra overrides.
OPTIONS: dict[str, str | None] = {
    "out": None,
    "annotated": None,
    "held_out_seed": "1000",
    "held_out_trials": "100",
    "speech_moves": "150",
    "gestures": "200",
}
#: The TSV columns an annotated file must have.
TSV_COLUMNS = ("text", "da", "action", "object", "location")
_GIVES_OT = ("give_ot", "give_ot_l")
_GIVES_L = ("give_l", "give_ot_l")
#: espeak-ng's voice and rate for the spoken inputs (the user study's participant's).
VOICE, SPEED = "en-us", 150


@dataclass(frozen=True)
class GoldInput:
    """One ELD input and its truth."""

    text: str
    da: str
    action: str
    ot: str | None
    l: str | None
    pointing: str | None = None
    placement: tuple[tuple[str, str], ...] = ()
    #: The target, where ELD has named it before this input (the robot's kind hint).
    known_ot: str | None = None
    where: str = ""
    #: HEL's move just before this input (action, DA, O_T, L, O), None at a trial's start:
    #: perception reads it (an acceptance needs a verification before it; a context
    #: classifier reads its action).
    after: tuple[str, str, str | None, str | None, str | None] | None = None


class Tally:
    """Counts of heard against said, for one source."""

    def __init__(self, task: FindTask) -> None:
        self.task = task
        self.das = task.dialogue_acts
        self.moves = eld_moves(task)
        self.da = np.zeros((len(self.das), len(self.das)), dtype=np.int64)
        self.move = np.zeros((len(self.moves), len(self.moves)), dtype=np.int64)
        self.slots = {k: np.zeros(4, dtype=np.int64) for k in ("ot", "l")}  # n, carried, sub, del
        self.n = 0

    def add(self, gold: GoldInput, heard: Heard, da_heard: str | None) -> None:
        self.n += 1
        if da_heard is not None:
            self.da[self.das.index(gold.da), self.das.index(da_heard)] += 1
        said = self.moves.index((gold.action, gold.da))
        got = (heard.action, heard.da)
        self.move[said, self.moves.index(got if got in self.moves else ("none", "none"))] += 1
        gesture_only = gold.action == "give_l" and gold.da == "none"
        for slot, gives, value, heard_value in (
            ("ot", _GIVES_OT, gold.ot, heard.ot),
            ("l", _GIVES_L, gold.l, heard.l),
        ):
            if gold.action not in gives or value is None or (slot == "l" and gesture_only):
                continue
            s = self.slots[slot]
            s[0] += 1
            if heard.action not in gives or heard_value is None:
                s[1] += heard.action in gives
                s[3] += 1
            else:
                s[1] += 1
                s[2] += heard_value != value

    def __iadd__(self, other: Tally) -> Tally:
        self.da += other.da
        self.move += other.move
        for k in self.slots:
            self.slots[k] += other.slots[k]
        self.n += other.n
        return self


def _matrix(a: np.ndarray) -> tuple[tuple[int, ...], ...]:
    return tuple(tuple(int(x) for x in row) for row in a)


def make_profile(
    task: FindTask,
    channel: str,
    tallies: dict[str, Tally],
    sources: dict[str, ProfileSource],
    pointing: tuple[int, int, int],
    command: str,
) -> PerceptionErrorProfile:
    """The pooled profile of the tallies (each named in ``sources``) and the gestures'."""
    pooled = Tally(task)
    for t in tallies.values():
        pooled += t
    names = tuple(tallies)
    slots = {k: SlotErrors(*(int(x) for x in pooled.slots[k]), sources=names) for k in ("ot", "l")}
    profile = PerceptionErrorProfile(
        task=task.name,
        channel=channel,
        dialogue_acts=task.dialogue_acts,
        eld_moves=eld_moves(task),
        da_confusion=Confusion(_matrix(pooled.da), names),
        move_confusion=Confusion(_matrix(pooled.move), names),
        slots=slots,
        pointing=PointingErrors(*pointing, sources=("gestures",)),
        sources=sources,
        command=command,
    )
    # what the file will hold must load: the same checks as a profile from disk
    return PerceptionErrorProfile.from_dict(profile.to_dict(), "<measured>", task)


def held_out_inputs(task: FindTask, n_trials: int, seed: int) -> list[GoldInput]:
    """Every ELD move of ``n_trials`` generated trials (no augmentation) with its truth."""
    trials = generate_corpus(
        task, SyntheticCorpusConfig(n_trials=n_trials, seed=seed, augment_ratio=0.0)
    )
    return [g for t in trials if not t.augmented for g in _trial_inputs(t)]


def _trial_inputs(trial: Trial) -> Iterator[GoldInput]:
    known = None
    after = None
    placement = tuple(sorted(trial.placement.items()))
    for i, m in enumerate(trial.moves):
        if m.speaker is not Speaker.ELD:
            after = (m.action, m.da, m.ot, m.l, m.o)
            continue
        yield GoldInput(
            m.text,
            m.da,
            m.action,
            m.ot,
            m.l,
            m.pointing,
            placement,
            known,
            f"{trial.id} move {i}",
            after,
        )
        if m.ot is not None and m.action in _GIVES_OT:
            known = m.ot


def read_annotated(path: str | Path, task: FindTask) -> list[GoldInput]:
    """The inputs of an annotated TSV (see the module docstring); a bad line raises
    ``ValueError`` naming the file, line, column and value."""
    path = Path(path)
    try:
        f = path.open(encoding="utf-8", newline="")
    except OSError as e:
        raise ValueError(f"annotated={path}: cannot read ({e.strerror or e})") from None
    out: list[GoldInput] = []
    with f:
        reader = csv.DictReader(f, delimiter="\t", quoting=csv.QUOTE_NONE)
        missing = [c for c in TSV_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(
                f"{path}:1: header {reader.fieldnames!r}: missing column(s) "
                f"{', '.join(missing)}; expected {', '.join(TSV_COLUMNS)} (tab-separated)"
            )
        for row in reader:
            line = reader.line_num

            def cell(col: str, row: dict = row) -> str | None:
                v = (row.get(col) or "").strip()
                return v or None

            def bad(col: str, value: object, allowed: str, line: int = line) -> ValueError:
                return ValueError(f"{path}:{line}: column '{col}' = {value!r}: {allowed}")

            da, action = cell("da") or "none", cell("action")
            if action not in task.eld_action_names:
                raise bad("action", action, f"allowed: {', '.join(task.eld_action_names)}")
            das = task.eld_action(action).das
            if da not in das:
                raise bad("da", da, f"allowed for action '{action}': {', '.join(das)}")
            ot, loc = cell("object"), cell("location")
            if ot is not None and not task.has("object", ot):
                raise bad("object", ot, f"allowed: {', '.join(task.object_names)} or empty")
            if loc is not None and not task.has("location", loc):
                raise bad("location", loc, f"allowed: {', '.join(task.location_names)} or empty")
            if action in _GIVES_OT and ot is None:
                raise bad("object", ot, f"action '{action}' gives O_T: name the object")
            if action in _GIVES_L and loc is None and da != "none":
                raise bad("location", loc, f"action '{action}' gives L: name the location")
            after = cell("after")
            if after is not None and after not in task.hel_action_names:
                raise bad("after", after, f"allowed: {', '.join(task.hel_action_names)} or empty")
            hel = (
                None if after is None else (after, task.hel_action(after).das[0], None, None, None)
            )
            out.append(
                GoldInput(
                    cell("text") or "", da, action, ot, loc, where=f"{path}:{line}", after=hel
                )
            )
    if not out:
        raise ValueError(f"{path}: no annotated line after the header")
    return out


class Scorer:
    """Runs inputs through the perception stack; speaks them first for channel ``wav``."""

    def __init__(self, perception: Perception, task: FindTask, wav_dir: Path | None) -> None:
        self.perception, self.task, self.wav_dir = perception, task, wav_dir
        self._i = 0

    def heard(self, g: GoldInput) -> tuple[Heard, str | None]:
        tracker = TrialTracker(self.task, dict(g.placement))
        tracker.hel_ot = g.known_ot
        if g.after is not None:
            tracker.last_hel = HelMoveResult(*g.after)
        words = g.text
        if self.wav_dir is not None and words.strip():
            self._i += 1
            wav = self.wav_dir / f"input-{self._i:05d}.wav"
            cmd = ["espeak-ng", "-v", VOICE, "-s", str(SPEED), "-w", str(wav), words]
            subprocess.run(cmd, check=True, capture_output=True)
            words = str(wav)
        line = f"{words} <point {g.pointing}>".strip() if g.pointing else words
        heard = self.perception.perceive(line, tracker)
        da = None  # the DA classifier alone, on what the channel made of the words
        if g.text.strip():
            da = self.perception.classifier.predict(heard.text) if heard.text.strip() else "none"
        return heard, da


def measure_pointing(perception: Perception, task: FindTask, per_location: int, seed: int):
    """(n, wrong, missed) of ``per_location`` noisy gestures at each location."""
    rng = np.random.default_rng(seed)
    g = perception.cfg.gesture
    n = wrong = missed = 0
    for loc in task.location_names:
        for _ in range(per_location):
            kp = synthetic_pointing(
                task,
                perception.calibration,
                loc,
                rng,
                g.position_noise_m,
                g.angle_noise_deg,
                person_position=g.person_position,
            )
            seen = perception.pointing.recognise(kp)
            n += 1
            missed += seen is None
            wrong += seen is not None and seen != loc
    return n, wrong, missed


def split_args(argv: Sequence[str]) -> tuple[dict[str, str | None], list[str]]:
    """This command's ``key=value`` options, and the rest (Hydra overrides)."""
    opts, rest = dict(OPTIONS), []
    for a in argv:
        key, eq, value = a.partition("=")
        if eq and key in OPTIONS:
            opts[key] = value
        else:
            rest.append(a)
    return opts, rest


def _int(opts: dict[str, str | None], key: str, minimum: int) -> int:
    v = opts[key]
    try:
        n = int(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SystemExit(f"{key}={v!r}: expected an integer >= {minimum}") from None
    if n < minimum:
        raise SystemExit(f"{key}={v!r}: expected an integer >= {minimum}")
    return n


def run(argv: Sequence[str]) -> PerceptionErrorProfile:
    opts, overrides = split_args(argv)
    if not opts["out"]:
        raise SystemExit("out=PATH is required: where to write the profile (JSON)")
    held_seed = _int(opts, "held_out_seed", 0)
    n_trials = _int(opts, "held_out_trials", 1)
    speech_moves = _int(opts, "speech_moves", 1)
    per_location = _int(opts, "gestures", 1)
    cfg = compose(overrides)
    torch.set_num_threads(max(1, int(cfg.trainer.threads)))
    task = task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), source="task")
    corpus = group(cfg, "corpus")
    if corpus.source is CorpusSource.synthetic and corpus.seed == held_seed:
        raise SystemExit(
            f"held_out_seed={held_seed}: the corpus (corpus.seed={corpus.seed}) trains the "
            "perception; choose another seed for held-out inputs"
        )
    pcfg = group(cfg, "perception")
    channel = str(pcfg.speech.channel)
    if channel not in ("text", "wav"):
        raise SystemExit(f"perception={channel}: calibrate the text or wav channel")
    trials = build_corpus(task, corpus)
    perception = build_perception(task, trials, corpus, pcfg)
    inputs = {"generator": held_out_inputs(task, n_trials, held_seed)}
    n_gen_trials = n_trials
    descriptions = {
        "generator": (
            f"every ELD move of {n_gen_trials} trials of the synthetic generator, seed "
            f"{held_seed} (the perception learnt from the corpus, seed {corpus.seed})"
        )
    }
    if opts["annotated"]:
        inputs["annotated"] = read_annotated(opts["annotated"], task)
        descriptions["annotated"] = f"the annotated utterances of {opts['annotated']}"
    wav_dir = None
    tmp = None
    if channel == "wav":
        if shutil.which("espeak-ng") is None:
            raise SystemExit("perception=wav speaks the inputs with espeak-ng, not installed")
        tmp = tempfile.TemporaryDirectory(prefix="findrl-calibrate-")
        wav_dir = Path(tmp.name)
        rng = random.Random(int(cfg.seed))
        for name, xs in inputs.items():
            if len(xs) > speech_moves:
                inputs[name] = [xs[i] for i in sorted(rng.sample(range(len(xs)), speech_moves))]
                descriptions[name] += (
                    f"; {speech_moves} of them drawn with seed {cfg.seed}, spoken by espeak-ng "
                    f"(voice {VOICE}, {SPEED} wpm)"
                )
            else:
                descriptions[name] += f"; spoken by espeak-ng (voice {VOICE}, {SPEED} wpm)"
    scorer = Scorer(perception, task, wav_dir)
    tallies: dict[str, Tally] = {}
    sources: dict[str, ProfileSource] = {}
    try:
        for name, xs in inputs.items():
            t = Tally(task)
            for i, g in enumerate(xs):
                t.add(g, *scorer.heard(g))
                if (i + 1) % 100 == 0:
                    log.info("%s: %d/%d inputs", name, i + 1, len(xs))
            tallies[name] = t
            kind = SourceKind.generated if name == "generator" else SourceKind.annotated
            sources[name] = ProfileSource(kind, t.n, descriptions[name])
    finally:
        if tmp is not None:
            tmp.cleanup()
    pointing = measure_pointing(perception, task, per_location, int(cfg.seed))
    g = pcfg.gesture
    sources["gestures"] = ProfileSource(
        SourceKind.gestures,
        pointing[0],
        f"{per_location} gestures at each location (pose noise {g.position_noise_m} m, "
        f"gesture noise {g.angle_noise_deg} deg, seed {cfg.seed}) through the pointing recogniser",
    )
    command = "python -m findrl.calibrate_errors " + " ".join(shlex.quote(a) for a in argv)
    profile = make_profile(task, channel, tallies, sources, pointing, command)
    for name in tallies:
        alone = make_profile(task, channel, {name: tallies[name]}, sources, pointing, command)
        print(f"## {name} ({sources[name].kind}, {tallies[name].n} inputs)\n")
        print(profile_table(alone))
    print(f"## pooled: {opts['out']}\n")
    print(profile_table(profile))
    profile.save(opts["out"])
    return profile


def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("findrl.interaction.perceive").setLevel(logging.WARNING)  # per input
    run(sys.argv[1:])


if __name__ == "__main__":
    main()
