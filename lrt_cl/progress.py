"""A dependency-free progress bar on stderr (steps, rate, ETA, one extra field).

Draws only on a terminal unless forced; quiet mode draws nothing."""
from __future__ import annotations

import sys
import time


def _fmt_time(s: float) -> str:
    if s != s or s == float("inf"):
        return "?"
    s = int(s)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class Progress:
    def __init__(self, total: float, label: str = "", unit: str = "steps", enabled: bool | None = None,
                 stream=None, min_interval: float = 0.2):
        self.total = float(total)
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        self.enabled = (self.stream.isatty() if enabled is None else enabled)
        self.start = time.perf_counter()
        self.last = 0.0
        self.min_interval = min_interval
        self.done = 0.0

    def update(self, done: float, extra: str = "") -> None:
        self.done = float(done)
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < self.min_interval and done < self.total:
            return
        self.last = now
        el = now - self.start
        rate = self.done / el if el > 0 else 0.0
        frac = min(1.0, self.done / self.total) if self.total > 0 else 1.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        bar = "#" * int(24 * frac) + "-" * (24 - int(24 * frac))
        msg = (f"\r{self.label} [{bar}] {100 * frac:5.1f}% {self.done:.3g}/{self.total:.3g} {self.unit}"
               f" {rate:.3g}/s ETA {_fmt_time(eta)}" + (f" {extra}" if extra else ""))
        self.stream.write(msg.ljust(100))
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
