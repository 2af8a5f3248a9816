"""Progress on stderr: a bar with an ETA on a terminal, a line now and then elsewhere.

On a terminal this is a tqdm bar. When stderr is not a terminal (a log file, CI) a bar's
carriage-return updates would pile up in the file, so :class:`Progress` writes one plain line
every ``interval`` seconds and one at the end instead.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO


def _clock(seconds: float) -> str:
    s = round(seconds)
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    """Progress of ``total`` units (``unit``) towards done, labelled ``label``.

    Args:
        label: what is progressing ("sweep", "train shelf rc seed 0", ...).
        total: units when done.
        unit: the unit's name, for the display.
        initial: units already done (a resumed run); the ETA counts only this session's rate.
        quiet: show nothing.
        interval: seconds between the lines written when the stream is not a terminal.
        stream: where to write (default stderr; stdout stays clean for ``--json``).
    """

    def __init__(
        self,
        label: str,
        total: int,
        unit: str = "",
        initial: int = 0,
        quiet: bool = False,
        interval: float = 60.0,
        stream: TextIO | None = None,
    ) -> None:
        self.label, self.total, self.unit = label, max(int(total), 1), unit
        self.done = self._start_done = int(initial)
        self.quiet, self.interval = quiet, interval
        self.stream = stream or sys.stderr
        self._t0 = time.perf_counter()
        self._last_line = self._t0
        self._closed = False
        self._bar: Any = None
        if not quiet and self.stream.isatty():
            from tqdm.auto import tqdm

            self._bar = tqdm(
                total=self.total, initial=self.done, desc=label, unit=unit or "it",
                smoothing=0.05, file=self.stream, dynamic_ncols=True,
            )  # fmt: skip

    def eta_s(self) -> float | None:
        """Seconds left at this session's mean rate (``None`` before any progress)."""
        gained = self.done - self._start_done
        if gained <= 0:
            return None
        rate = gained / max(time.perf_counter() - self._t0, 1e-9)
        return max(self.total - self.done, 0) / rate

    def line(self, extra: str = "") -> str:
        """The plain progress line: done/total, percent, elapsed, ETA."""
        eta = self.eta_s()
        unit = f" {self.unit}" if self.unit else ""
        return (
            f"{self.label}: {self.done}/{self.total}{unit} ({self.done / self.total:.0%}), "
            f"elapsed {_clock(time.perf_counter() - self._t0)}, "
            f"ETA {_clock(eta) if eta is not None else '?'}" + (f"; {extra}" if extra else "")
        )

    def update_to(self, done: int, extra: str = "") -> None:
        """Set the units done (clipped to ``total``)."""
        self.done = min(int(done), self.total)
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.n = self.done
            if extra:
                self._bar.set_postfix_str(extra, refresh=False)
            self._bar.refresh()
            return
        now = time.perf_counter()
        if now - self._last_line >= self.interval or self.done >= self.total:
            self._last_line = now
            print(self.line(extra), file=self.stream, flush=True)
            if self.done >= self.total:
                self._closed = True

    def close(self, extra: str = "") -> None:
        """Finish: the bar closes; elsewhere a last line unless the end was just written."""
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.close()
        elif not self._closed:
            print(self.line(extra), file=self.stream, flush=True)
        self._closed = True

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["Progress"]
