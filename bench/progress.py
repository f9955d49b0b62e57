"""Progress of a suite: a bar with done / failed / ETA on a terminal, plain lines elsewhere (CI)."""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, TextIO


class Progress:
    def __init__(self, total: int, skipped: int = 0, stream: TextIO | None = None, bar: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.total = total
        self.done = 0
        self.failed = 0
        self.skipped = skipped
        self.t0 = time.monotonic()
        self.running: dict[str, float] = {}  # what is being mapped now, and since when
        self._lock = threading.Lock()
        use_bar = self.stream.isatty() if bar is None else bar
        self._bar: Any = None
        if use_bar and total:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit="run", file=self.stream, dynamic_ncols=True)
        elif total:
            print(f"bench: {total} runs to do ({skipped} already done)", file=self.stream, flush=True)

    def _eta(self) -> str:
        if not self.done:
            return "?"
        rest = (time.monotonic() - self.t0) / self.done * (self.total - self.done)
        return f"{int(rest // 60)}m{int(rest % 60):02d}s"

    @staticmethod
    def label(row: dict[str, Any]) -> str:
        return f"{row.get('mapper')} on {row.get('dataset')} (seed {row.get('seed')})"

    def _postfix(self) -> str:
        now = time.monotonic()
        busy = ", ".join(f"{k} {now - t:.0f}s" for k, t in self.running.items())
        return f"failed {self.failed}" + (f"; running: {busy}" if busy else "")

    def start(self, what: str) -> None:
        """A run began (called from the pool's threads)."""
        with self._lock:
            self.running[what] = time.monotonic()
            if self._bar is not None:
                self._bar.set_postfix_str(self._postfix())
            else:
                print(f"bench: started {what} ({len(self.running)} running)", file=self.stream, flush=True)

    def stopped(self, what: str) -> None:
        """A run's worker returned (called from the pool's thread before it takes the next run, so the next
        run's start never counts this one as still running)."""
        with self._lock:
            self.running.pop(what, None)

    def update(self, row: dict[str, Any]) -> None:
        with self._lock:
            self.done += 1
            if row.get("status") != "ok":
                self.failed += 1
            what = self.label(row)
            self.running.pop(what, None)
            if self._bar is not None:
                self._bar.set_postfix_str(self._postfix(), refresh=False)
                self._bar.update(1)
            else:
                tail = "" if row.get("status") == "ok" else f" FAILED: {row.get('error')}"
                print(f"bench: [{self.done}/{self.total}] {what}{tail}; {self.failed} failed, ETA {self._eta()}",
                      file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
