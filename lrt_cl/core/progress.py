"""Progress on stderr (done/total, rate, ETA, one extra field), without dependencies.

On a terminal a bar redrawn in place; elsewhere (CI logs, nohup, a pipe) a plain
line at most every LINE_INTERVAL seconds and one at the end; quiet mode
(enabled=False) prints nothing."""
from __future__ import annotations

import sys
import time


def _fmt_time(s: float) -> str:
    if s != s or s == float("inf"):
        return "?"
    s = int(s)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


#: seconds between the plain progress lines written where stderr is not a terminal
LINE_INTERVAL = 10.0


class Progress:
    """``enabled``: None draws a bar on a terminal and plain lines elsewhere; True forces
    the bar; False prints nothing.  ``lines`` forces the plain lines.  ``initial``: the work
    already done before this bar (a resumed run), left out of the rate and the ETA."""

    def __init__(self, total: float, label: str = "", unit: str = "steps", enabled: bool | None = None,
                 stream=None, min_interval: float = 0.2, lines: bool | None = None, initial: float = 0.0):
        self.total = float(total)
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        tty = _isatty(self.stream)
        self.enabled = True if enabled is None else bool(enabled)
        self.lines = (not tty and enabled is None) if lines is None else bool(lines)
        self.start = time.perf_counter()
        self.last = self.start if self.lines else 0.0
        self.min_interval = LINE_INTERVAL if self.lines else min_interval
        self.initial = self.done = float(initial)
        self._final_written = False

    def update(self, done: float, extra: str = "") -> None:
        self.done = float(done)
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < self.min_interval and done < self.total:
            return
        if self.lines and done >= self.total:
            if self._final_written:
                return
            self._final_written = True
        self.last = now
        el = now - self.start
        rate = (self.done - self.initial) / el if el > 0 else 0.0
        frac = min(1.0, self.done / self.total) if self.total > 0 else 1.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        counts = (f"{100 * frac:5.1f}% {self.done:.3g}/{self.total:.3g} {self.unit} {rate:.3g}/s "
                  f"ETA {_fmt_time(eta)}" + (f" {extra}" if extra else ""))
        if self.lines:
            self.stream.write(f"{self.label}: {counts} (elapsed {_fmt_time(el)})\n")
        else:
            bar = "#" * int(24 * frac) + "-" * (24 - int(24 * frac))
            self.stream.write(f"\r{self.label} [{bar}] {counts}".ljust(100))
        self.stream.flush()

    def close(self) -> None:
        if not self.enabled:
            return
        if self.lines:
            if not self._final_written and self.done > self.initial:
                self.last = float("-inf")
                self.update(self.done)
            return
        self.stream.write("\n")
        self.stream.flush()


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
