"""Stage lines on stderr for commands that can run for seconds (docs/benchmarks.md, issue 16).

A stage's line appears only once the stage has run for ``after_s`` (so a quick command prints
nothing extra), and its end is then printed with the stage's time:

    with stages.stage("planning (zones)"):     # after 2 s: "  planning (zones) ..."
        route = plan(...)                      # at the end: "  planning (zones): 3.4 s"

Standard library only: command modules import it at start-up.
"""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager, nullcontext
from typing import Callable, ContextManager, Iterator

StageFn = Callable[[str], ContextManager[None]]


def no_stages(text: str) -> ContextManager[None]:
    """The stage function that prints nothing (the library's default)."""
    return nullcontext()


class Stages:
    """Timed stage lines through ``echo`` (e.g. a stderr writer), shown after ``after_s``."""

    def __init__(self, echo: Callable[[str], None], *, after_s: float = 2.0, enabled: bool = True):
        self.echo = echo
        self.after_s = after_s
        self.enabled = enabled
        self._lock = threading.Lock()

    @contextmanager
    def stage(self, text: str) -> Iterator[None]:
        if not self.enabled:
            yield
            return
        shown = threading.Event()

        def show() -> None:
            with self._lock:
                shown.set()
                self.echo(f"  {text} ...")

        t0 = time.perf_counter()
        timer = threading.Timer(self.after_s, show)
        timer.daemon = True
        timer.start()
        try:
            yield
        except BaseException:
            timer.cancel()  # the error's own message follows; no time for a stage that failed
            raise
        timer.cancel()
        with self._lock:  # the timer either printed already or never will
            if shown.is_set():
                self.echo(f"  {text}: {time.perf_counter() - t0:.1f} s")
