"""The one-line progress bar of ``safetrack reproduce`` (stderr, throttled)."""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO

# ---------------------------------------------------------------------- progress bar ---


class ProgressBar:
    """A progress bar on a text stream (stderr by default): redrawn in place with ``\\r`` on a
    terminal, whole lines (no carriage return) in a log file or a pipe.

    The bar advances by whole items (runs) and, within an item, by the fraction reported to
    :meth:`update`. Redraws are throttled to ``min_interval`` seconds.
    """

    def __init__(
        self,
        total: int,
        stream: TextIO | None = None,
        enabled: bool = True,
        width: int = 28,
        min_interval: float = 0.2,
    ) -> None:
        self.total = max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.width = width
        isatty = getattr(self.stream, "isatty", None)
        self._tty = bool(callable(isatty) and isatty())
        # Not a terminal (a log file, a pipe): a line every 5 s so the log stays short.
        self.min_interval = min_interval if self._tty else 5.0
        self.done = 0
        self.fraction = 0.0
        self.label = ""
        self.start_time = time.perf_counter()
        self._last_draw = -math.inf
        self._drawn = False

    def start(self, label: str) -> None:
        self.label = label
        self.fraction = 0.0
        self._draw()

    def update(self, fraction: float) -> None:
        if math.isfinite(fraction):
            self.fraction = min(max(float(fraction), 0.0), 1.0)
        self._draw()

    def finish_item(self) -> None:
        self.done = min(self.done + 1, self.total)
        self.fraction = 0.0
        self._draw()

    def close(self) -> None:
        if self.enabled:
            self.label = "done"
            self._draw(force=True)
        if self.enabled and self._drawn and self._tty:
            self.stream.write("\n")
            self.stream.flush()
        self._drawn = False

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last_draw < self.min_interval:
            return
        self._last_draw = now
        total_fraction = min((self.done + self.fraction) / self.total, 1.0)
        filled = int(round(self.width * total_fraction))
        bar = "#" * filled + "." * (self.width - filled)
        line = (f"[{bar}] {self.done}/{self.total} {100.0 * total_fraction:5.1f}% "
                f"{now - self.start_time:6.1f} s  {self.label}")
        if self._tty:  # redraw in place
            self.stream.write(f"\r{line[:110]:<110}")
        else:  # a log file or a pipe: whole lines, no carriage returns
            self.stream.write(line.rstrip() + "\n")
        self.stream.flush()
        self._drawn = True


