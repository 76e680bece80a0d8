"""Progress of long steps: a tqdm bar on a terminal, plain log lines (with the time left at the mean rate so far)
otherwise, nothing when quiet."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

LOG_EVERY_S = 10.0
"""Seconds between plain log lines when stderr is not a terminal."""


class Progress:
    """One progress display at a time, reused for successive tasks."""

    def __init__(self, stream=None, quiet: bool = False):
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet
        self._bar = None
        self._plain = None

    def start(self, label: str, total: int, unit: str = "it") -> None:
        self.close()
        if self.quiet:
            return
        if getattr(self.stream, "isatty", lambda: False)():
            self._bar = tqdm(total=total, desc=label, unit=unit, file=self.stream, leave=False)
        else:
            self._plain = {"label": label, "total": total, "done": 0, "unit": unit,
                           "t0": time.monotonic(), "last": time.monotonic()}
            print(f"{label}: started", file=self.stream, flush=True)

    def update(self, n: int = 1) -> None:
        if self._bar is not None:
            self._bar.update(n)
        elif self._plain is not None:
            p = self._plain
            p["done"] += n
            now = time.monotonic()
            if now - p["last"] >= LOG_EVERY_S:
                p["last"] = now
                elapsed, done = now - p["t0"], p["done"]
                left = f", about {elapsed / done * (p['total'] - done):.0f} s left" if 0 < done < p["total"] else ""
                print(f"{p['label']}: {done}/{p['total']} {p['unit']} ({elapsed:.0f} s{left})",
                      file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self._plain is not None:
            p = self._plain
            print(f"{p['label']}: done in {time.monotonic() - p['t0']:.1f} s", file=self.stream, flush=True)
        self._bar = self._plain = None

    def message(self, text: str) -> None:
        if not self.quiet:
            (tqdm.write if self._bar is not None else print)(text, file=self.stream)
