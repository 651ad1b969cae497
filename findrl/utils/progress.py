"""tqdm progress bars for findrl's long loops, for the person at the terminal.

A bar shows only where stderr is a terminal (tqdm's ``disable=None``) and ``findrl``'s logging
shows INFO (a quiet run stays quiet); ``FINDRL_PROGRESS=0`` turns bars off, ``=1`` on even
without a terminal. While a bar is open, log lines printed to the console go through
``tqdm.write`` so they do not break it. The periodic log lines stay: the bar is for the eye,
the log for the record.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

T = TypeVar("T")


def progress_disabled() -> bool | None:
    """tqdm's ``disable``: True (off), False (on) or None (on where stderr is a terminal)."""
    forced = os.environ.get("FINDRL_PROGRESS", "")
    if forced in ("0", "1"):
        return forced == "0"
    if not logging.getLogger("findrl").isEnabledFor(logging.INFO):
        return True
    return None


def _console_loggers() -> list[logging.Logger]:
    """The loggers that print to the console themselves: the root (Hydra's console handler)
    and libraries' own (torchrl's); tqdm's redirect replaces exactly their console handlers."""

    def prints(logger: logging.Logger) -> bool:
        return any(
            isinstance(h, logging.StreamHandler) and h.stream in (sys.stdout, sys.stderr)
            for h in logger.handlers
        )

    named = [x for x in logging.root.manager.loggerDict.values() if isinstance(x, logging.Logger)]
    return [lg for lg in [logging.root, *named] if prints(lg)]


class ProgressBar(tqdm):
    """A tqdm bar that routes console log lines through ``tqdm.write`` while it is open."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("disable", progress_disabled())
        kwargs.setdefault("dynamic_ncols", True)
        kwargs.setdefault("leave", False)  # the log keeps the record; the screen stays clean
        super().__init__(*args, **kwargs)
        self._redirect: contextlib.AbstractContextManager[None] | None = None
        if not self.disable:
            self._redirect = logging_redirect_tqdm(_console_loggers(), tqdm_class=tqdm)
            self._redirect.__enter__()

    def close(self) -> None:
        super().close()
        redirect, self._redirect = getattr(self, "_redirect", None), None
        if redirect is not None:
            redirect.__exit__(None, None, None)


def progress_bar(total: int | None, desc: str, unit: str, *, initial: int = 0) -> ProgressBar:
    """A bar of ``total`` ``unit`` (rates in unit/s) to ``update``; close it (or ``with`` it)."""
    return ProgressBar(total=total, initial=initial, desc=desc, unit=unit)


def progress_iter(
    items: Iterable[T], desc: str, unit: str, *, total: int | None = None, initial: int = 0
) -> Iterator[T]:
    """``items`` with a bar that advances by one per item and closes when they end."""
    return iter(ProgressBar(items, total=total, initial=initial, desc=desc, unit=unit))
