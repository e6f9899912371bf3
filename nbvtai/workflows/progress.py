"""Progress of long work as plain lines, for output that is a log (a background job's, a batch system's).

Rich's progress bars draw on a terminal only: off one, a transient bar prints nothing and a kept one prints
once, at the end. :class:`LogProgress` fills that gap for ``nbv eval`` and ``nbv train`` (and so ``nbv
experiment``): one line at most every few minutes, with the work done, the time taken and the time left.
"""

from __future__ import annotations

import time

from rich.console import Console

LOG_PROGRESS_EVERY_S = 300.0
"""Seconds between two progress lines in a log."""


class LogProgress:
    """Progress lines on ``console`` when it is not a terminal (on a terminal the caller's bar shows it).

    Args:
        console: where to print.
        label: what the work is (printed as it is, without markup).
        total: the amount of work, in the unit of :meth:`update`'s ``completed``.
        unit: that unit's name, plural (``"episodes"``, ``"env steps"``).
        every_s: the least number of seconds between two lines.
    """

    def __init__(self, console: Console, label: str, total: float, unit: str, every_s: float = LOG_PROGRESS_EVERY_S):
        self.console = console
        self.label, self.total, self.unit, self.every_s = label, float(total), unit, float(every_s)
        self.active = not console.is_terminal
        self.clock = time.monotonic
        self.started = self.last_line = self.clock()
        self.start_completed: float | None = None

    def update(self, completed: float) -> None:
        """Print a line if the output is a log and ``every_s`` seconds have passed since the last (or the start).

        The time left is the work left at this run's own rate: work found done at the first update (a resumed
        run's) does not count towards it.
        """
        if not self.active:
            return
        if self.start_completed is None:
            self.start_completed = completed
        now = self.clock()
        if now - self.last_line < self.every_s:
            return
        self.last_line = now
        elapsed = now - self.started
        done_here = completed - self.start_completed
        left = ""
        if done_here > 0 and completed < self.total:
            left = f", about {(self.total - completed) * elapsed / done_here / 60.0:.0f} min left"
        amount = f"{completed:.1f}" if completed != int(completed) else f"{int(completed):,}"
        self.console.print(
            f"{self.label}: {amount} of {self.total:,.0f} {self.unit} after {elapsed / 60.0:.0f} min{left}",
            soft_wrap=True, highlight=False, markup=False,
        )  # fmt: skip
