"""``python -m findrl.interact +policy=PATH|hbatn|expert|random``: trials with a person as ELD.

The paper's Fig. 1 with a person in the loop: perception (speech or typed text, the DA
classifier, the action extractor, pointing), the policy as HEL on the tracked state, execution
(text, speech, robot). The perceived intent vector is shown at every turn; every move goes into
``session.jsonl`` (the corpus schema) as it happens, so a Ctrl-C loses nothing; at the end, the
paper's survey. Writes into the run folder: ``session.jsonl``, ``session.md``/``.json``,
``survey.json``, ``robot_images/`` (pybullet).

    python -m findrl.interact +policy=outputs/2026-12-14/10-00-00/best.pt
    python -m findrl.interact +policy=hbatn robot=pybullet interaction.trials=3
    python -m findrl.interact +policy=hbatn perception=wav      # each line: a WAV file
    python -m findrl.interact +policy=hbatn perception=microphone execution.speech.backend=pyttsx3

Typed input: words, with ``<point drawer>`` for a pointing gesture; ``give up`` ends the
trial as failed (the next one starts), ``quit`` ends the session.
"""

from __future__ import annotations

import signal
import sys

if __name__ == "__main__":  # Ctrl-C while the imports load (seconds): no traceback, exit 130

    def _interrupted_at_start_up(signum: int, frame: object) -> None:
        sys.stderr.write("findrl.interact: interrupted\n")
        raise SystemExit(130)

    # findrl.cli.entry.hydra_entry puts Ctrl-C back to KeyboardInterrupt once the config is
    # composed (Hydra's composing, after the imports, is start-up too)
    _interrupted_at_start_up.findrl_start_up = True  # type: ignore[attr-defined]
    signal.signal(signal.SIGINT, _interrupted_at_start_up)

import json
import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig

from findrl.cli.entry import hydra_entry, task_of
from findrl.config import group, register_schemas
from findrl.corpus.source import build_corpus
from findrl.interaction.assemble import build_executor, build_perception, session_policy
from findrl.interaction.session import InteractiveSession, SessionIO, SessionResult
from findrl.paths import CONF_DIR
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("findrl.interact")
register_schemas()


class ConsoleIO:
    """The person at the terminal: prompts on stdout, answers from stdin.

    Stdin is decoded as UTF-8 with replacement: undecodable bytes become U+FFFD, which
    perception answers by asking again (never a crash, never a move)."""

    def __init__(self) -> None:
        reconfigure = getattr(sys.stdin, "reconfigure", None)
        if reconfigure is not None:
            reconfigure(encoding="utf-8", errors="replace")

    def ask(self, prompt: str) -> str:
        return input(prompt)  # raises EOFError at the end of the input

    def tell(self, text: str) -> None:
        sys.stdout.write(text + "\n")
        sys.stdout.flush()


def run(cfg: DictConfig, out: Path, io: SessionIO) -> SessionResult:
    task = task_of(cfg)
    corpus = group(cfg, "corpus")
    trials = build_corpus(task, corpus)
    spec, policy = session_policy(cfg, task, trials)
    io.tell(f"HEL policy: {spec}; building perception (first run: trains the DA classifier)...")
    perception = build_perception(task, trials, corpus, group(cfg, "perception"))
    executor, robot = build_executor(task, group(cfg, "execution"), group(cfg, "robot"), out)
    session = InteractiveSession(
        task,
        policy,
        perception,
        executor,
        io,
        out / "session.jsonl",
        group(cfg, "interaction"),
        seed=int(cfg.seed),
    )
    interrupted = False
    try:
        result = session.run()
    except KeyboardInterrupt:
        io.tell(f"\n(interrupted: every move so far is in {session.log.path})")
        result, interrupted = session.result(), True
    finally:
        robot.shutdown()
    write_results(result, out, perception.gestures)
    if interrupted:  # the results are written: the entry point exits with ExitCode.interrupted
        raise KeyboardInterrupt
    return result


def write_results(
    result: SessionResult, out: Path, gestures: list[tuple[str | None, str | None]]
) -> None:
    data = result.to_dict()
    known = [(want, got) for want, got in gestures if want is not None]
    if known:
        data["session/pointing_errors"] = sum(w != g for w, g in known) / len(known)
    atomic_write_text(out / "session.json", json.dumps(data, indent=2) + "\n")
    atomic_write_text(out / "session.md", "# Interactive session\n\n" + result.to_markdown())
    if result.survey is not None:
        result.survey.save(out / "survey.json")
    log.info("session: %s", {k: v for k, v in data.items() if k.startswith("session/")})


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
@hydra_entry("findrl.interact")
def main(cfg: DictConfig, out: Path) -> None:
    # the console is the person's: only warnings there; the run's log file keeps everything
    for handler in logging.getLogger().handlers:
        if type(handler) is logging.StreamHandler:
            handler.setLevel(logging.WARNING)
    result = run(cfg, out, ConsoleIO())
    if any(t.ended == "quit" for t in result.trials) or result.survey is None:
        log.info("session ended early; the log is %s", result.log_path)


if __name__ == "__main__":
    main()
