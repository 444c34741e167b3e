"""A sweep's progress: runs done, ETA and the success rate, as a tqdm bar on a terminal and
plain lines on stderr otherwise (logs, CI)."""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

from eospp.experiments.records import is_finished


class Progress:
    """Runs done, ETA and the current success rate: a tqdm bar on a terminal, plain lines
    on stderr otherwise (logs, CI)."""

    def __init__(self, enabled: bool = True, stream: Any = None, tty: bool | None = None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self._bar: Any = None

    def start(self, total: int, finished: Sequence[dict[str, Any]]) -> None:
        self.total = total
        self.done = len(finished)
        self.successes = sum(bool(r.get("success")) for r in finished)
        self.failed = 0
        self.started = self.done
        self.t0 = time.monotonic()
        if not self.enabled:
            return
        if self.tty:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=self.done, unit="run", file=self.stream,
                             dynamic_ncols=True)
            self._bar.set_postfix_str(self._rate())
        elif self.done:
            print(f"resuming: {self.done}/{total} runs already finished", file=self.stream,
                  flush=True)

    def _rate(self) -> str:
        return f"success {self.successes}/{self.done}" if self.done else "success -"

    def update(self, record: dict[str, Any]) -> None:
        self.done += 1
        self.successes += bool(record.get("success"))
        self.failed += not is_finished(record)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(1)
            self._bar.set_postfix_str(self._rate())
            return
        this_session = self.done - self.started
        elapsed = time.monotonic() - self.t0
        eta = elapsed / this_session * (self.total - self.done)
        what = (f"error: {record['error']}" if record.get("error") else
                f"{record['outcome']}, {record['steps']} steps")
        line = (f"[{self.done}/{self.total}] {record['scenario']} {record['planner']} run "
                f"{record['run']}: {what} · {self._rate()} · elapsed {_hms(elapsed)}, "
                f"eta {_hms(eta)}")
        try:
            print(line, file=self.stream, flush=True)
        except OSError:  # stderr closed (e.g. piped into `head`): the sweep goes on silently
            self.enabled = False

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None



def _hms(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else \
        f"{s // 60}:{s % 60:02d}"
