"""A study's progress: done / total, the best so far and an ETA; one line per finished job when not on a terminal."""

from __future__ import annotations

import sys
import time


def _hms(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class StudyProgress:
    def __init__(self, what: str, total: int, enabled: bool = True, stream=None):
        self.what, self.total, self.done = what, total, 0
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(enabled and isatty and isatty())
        self.t0 = time.perf_counter()

    def eta_s(self) -> float | None:
        if not self.done:
            return None
        return (time.perf_counter() - self.t0) / self.done * (self.total - self.done)

    def step(self, line: str, best: str = "") -> None:
        """One more job done; `line` says what it gave, `best` the best so far."""
        self.done += 1
        if not self.enabled:
            return
        eta = self.eta_s()
        head = f"{self.what} {self.done}/{self.total}"
        tail = (f"; best so far {best}" if best else "") + (f"; ETA {_hms(eta)}" if eta is not None and self.done < self.total else "")
        if self.tty:
            self.stream.write(f"\r{head}: {line}{tail}"[:160].ljust(160))
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(f"{head}: {line}{tail}\n")
        self.stream.flush()
