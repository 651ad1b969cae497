"""What every ``python -m findrl.*`` entry point does around its work: check the whole config
before any work, and end on bad input with a short message instead of a traceback.

:func:`validate_config` builds every config group's dataclass (each checks its values in
``__post_init__``), the task, and the relations between groups, in one pass right after Hydra
composed the config: ``error.p_ot=2`` or ``buffer.batch_size=100000`` fail before a corpus is
generated or a simulator trained.

:func:`hydra_entry` wraps an entry point's ``run(cfg, out)``. Expected errors (bad config values,
corpus lines, task files, checkpoints, audio, missing files: :data:`EXPECTED`) print one line
naming the file or key, the value and what is allowed, and exit with
:attr:`ExitCode.bad_input`; Ctrl-C exits with :attr:`ExitCode.interrupted` without a
traceback. A run folder that the failed run created and that holds nothing but Hydra's own
files is removed, so bad input leaves no new files (a folder with results, e.g. one being
resumed, is never touched). ``FINDRL_DEBUG=1`` or ``HYDRA_FULL_ERROR=1`` re-raises, for the
traceback.
"""

from __future__ import annotations

import enum
import functools
import logging
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from omegaconf.errors import OmegaConfBaseException

from findrl.config import SCHEMAS, group
from findrl.participants import participants_of
from findrl.task.config import task_of

log = logging.getLogger(__name__)
T = TypeVar("T")


class ExitCode(enum.IntEnum):
    """The exit codes of findrl's entry points."""

    ok = 0
    #: An unexpected error (a bug): Python's traceback.
    error = 1
    #: Bad input: a config value, corpus line, task file, checkpoint, audio or input file.
    bad_input = 2
    #: Interrupted by Ctrl-C (128 + SIGINT, as shells report it).
    interrupted = 130


class ConfigError(ValueError):
    """A config value, or a relation between values, that cannot work."""


#: The errors that are the user's input, not a bug: a ValueError subclass names what is wrong
#: (CorpusError, TaskConfigError, CheckpointError, AudioError, ConfigError and the dataclasses'
#: checks), a missing file names the path.
EXPECTED: tuple[type[BaseException], ...] = (
    ValueError,
    FileNotFoundError,
    IsADirectoryError,
    NotADirectoryError,
    PermissionError,
    OmegaConfBaseException,
)


def validate_config(cfg: DictConfig) -> dict[str, Any]:
    """Check the whole config before any work; returns each group's dataclass.

    Raises:
        ConfigError: ``key = value: expected ...`` for a value or a relation between groups.
        ValueError: from a group's own checks (its message names the key), or
            :class:`~findrl.task.TaskConfigError` for the task.
    """
    seed = cfg.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"seed = {seed!r}: expected an integer >= 0")
    groups: dict[str, Any] = {}
    for name in SCHEMAS:
        if name in cfg:
            try:
                groups[name] = group(cfg, name)
            except OmegaConfBaseException as e:  # a value of the wrong type for its field
                key = getattr(e, "full_key", None) or name
                raise ConfigError(f"{key}: {str(e).splitlines()[0]}") from None
    if "task" in cfg:
        task_of(cfg)
    if "participant" in cfg:  # its options have their own schemas (findrl.participants)
        groups["participant"] = participants_of(cfg)
    buffer = groups.get("buffer")
    if buffer is not None and buffer.batch_size > buffer.size:
        raise ConfigError(
            f"buffer.batch_size = {buffer.batch_size}: expected <= buffer.size ({buffer.size})"
        )
    agent = groups.get("agent")
    k = getattr(getattr(agent, "dqn", None), "updates_per_call", 1)
    if k > 1 and buffer is not None and str(buffer.sampler) != "uniform":
        raise ConfigError(
            f"agent.dqn.updates_per_call = {k}: needs buffer.sampler = uniform (given "
            f"{buffer.sampler}: a sampler without replacement ends its passes with a smaller "
            "batch)"
        )
    if getattr(groups.get("trainer"), "seeds", 1) > 1:  # trainer.seeds (multiseed)
        from findrl.trainers.multiseed import check_config

        try:
            check_config(groups)
        except ValueError as e:
            raise ConfigError(str(e)) from None
    return groups


def _debug() -> bool:
    return any(os.environ.get(v, "") not in ("", "0") for v in ("FINDRL_DEBUG", "HYDRA_FULL_ERROR"))


#: Seconds between Hydra making the run folder and the entry point starting (its logging set-up;
#: on a loaded machine more than a second): a folder that recent is this run's.
_STARTUP_S = 30.0


def _only_hydra_files(out: Path, since: float) -> bool:
    """Whether ``out`` was made by this run and holds only Hydra's config copy and log."""
    try:
        if out.stat().st_mtime < since - _STARTUP_S or not out.is_dir():
            return False
        return all(p.name == ".hydra" or p.suffix == ".log" for p in out.iterdir())
    except OSError:
        return False


def report_and_exit(prog: str, error: BaseException, cleanup: Callable[[], None] | None = None):
    """Print ``prog: error: message`` (the first lines of it) and exit with the error's code."""
    if cleanup is not None:
        cleanup()
    if isinstance(error, KeyboardInterrupt):
        sys.stderr.write(f"{prog}: interrupted\n")
        sys.exit(ExitCode.interrupted)
    message = str(error).strip() or type(error).__name__
    if isinstance(error, OSError) and error.filename is not None and error.strerror:
        message = f"{error.filename}: {error.strerror}"
    lines = message.splitlines()
    text = "\n".join(lines[:6]) + ("\n..." if len(lines) > 6 else "")
    sys.stderr.write(f"{prog}: error: {text}\n")
    sys.exit(ExitCode.bad_input)


def _drop_file_handlers(folder: Path) -> None:
    """Close and detach every log handler that writes into ``folder``.

    Closing is not enough (``logging.shutdown``): a closed ``FileHandler`` that is still attached
    opens its file again on the next record, and raises once the folder is gone.
    """
    folder = folder.resolve()
    loggers = [logging.getLogger()] + [
        lg for lg in logging.Logger.manager.loggerDict.values() if isinstance(lg, logging.Logger)
    ]
    for lg in loggers:
        for h in list(lg.handlers):
            if isinstance(h, logging.FileHandler) and Path(h.baseFilename).resolve().is_relative_to(
                folder
            ):
                lg.removeHandler(h)
                h.close()


def _end_start_up() -> None:
    """Ctrl-C is a KeyboardInterrupt again (caught below) where an entry point's start-up
    handler (marked ``findrl_start_up``) covered its imports and Hydra's composing."""
    handler = signal.getsignal(signal.SIGINT)
    if getattr(handler, "findrl_start_up", False) and threading.current_thread() is (
        threading.main_thread()
    ):
        signal.signal(signal.SIGINT, signal.default_int_handler)


def hydra_entry(prog: str) -> Callable[[Callable[[DictConfig, Path], T]], Callable[..., T]]:
    """Wrap ``run(cfg, out)`` for ``@hydra.main``: validate, run, and end cleanly on bad input.

    Example::

        @hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
        @hydra_entry("findrl.train")
        def main(cfg, out): ...
    """

    def wrap(run: Callable[[DictConfig, Path], T]) -> Callable[..., T]:
        @functools.wraps(run)
        def main(cfg: DictConfig) -> T:
            started = time.time()
            out = Path(HydraConfig.get().runtime.output_dir)

            def cleanup() -> None:
                if not _only_hydra_files(out, started):
                    return
                _drop_file_handlers(out)  # the log file is closed before its folder goes
                shutil.rmtree(out, ignore_errors=True)
                # the day's folder and outputs/, where this run made them and left them empty
                for parent in out.parents:
                    if parent == Path.cwd() or not parent.is_dir():
                        break
                    if any(parent.iterdir()) or parent.stat().st_mtime < started - _STARTUP_S:
                        break
                    parent.rmdir()

            _end_start_up()
            try:
                validate_config(cfg)
                return run(cfg, out)
            except KeyboardInterrupt as e:
                if _debug():
                    raise
                report_and_exit(prog, e)
            except EXPECTED as e:
                if _debug():
                    raise
                report_and_exit(prog, e, cleanup)
            raise AssertionError("unreachable")  # report_and_exit exits

        return main

    return wrap
