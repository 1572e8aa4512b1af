"""Progress of a long stage: a tqdm bar on a terminal, one line when the stage ends otherwise.

``make demo > log`` used to fill the log with every redraw of every bar (95 bar lines, 40 KB for one demo); a file or
a pipe gets ``<stage>: 3/3 episodes in 12 s (loss=0.123)`` instead. ``DEXBEV_PROGRESS=bar`` or ``line`` forces one.
"""

from __future__ import annotations

import os
import sys
import time


def progress_bar(
    iterable=None, *, desc: str = "", total: int | None = None, unit: str = "it", disable: bool = False, **kw
):
    """``tqdm(iterable, desc=..., total=..., unit=...)`` where stderr is a terminal, else a ``StageLine``."""
    mode = os.environ.get("DEXBEV_PROGRESS") or ("bar" if sys.stderr.isatty() else "line")
    if mode == "bar":
        from tqdm import tqdm

        return tqdm(iterable, desc=desc, total=total, unit=unit, disable=disable, **kw)
    return StageLine(iterable, desc=desc, total=total, unit=unit, disable=disable, initial=kw.get("initial", 0))


class StageLine:
    """The part of tqdm's interface the stages use, printing one line to stderr when closed."""

    def __init__(self, iterable=None, *, desc="", total=None, unit="it", disable=False, initial=0):
        self.iterable, self.desc, self.unit, self.disable = iterable, desc, unit, disable
        self.total = total if total is not None else (len(iterable) if hasattr(iterable, "__len__") else None)
        self.n = self._start = initial
        self.postfix = ""
        self._t0 = time.perf_counter()
        self._closed = False

    def __iter__(self):
        try:
            for item in self.iterable:
                yield item
                self.n += 1
        finally:
            self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix(self, **values) -> None:
        self.postfix = ", ".join(f"{k}={v}" for k, v in values.items())

    def write(self, message: str) -> None:  # a message, to stdout as tqdm.write does; the stage's line goes to stderr
        if not self.disable:
            print(message, flush=True)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.disable:
            return
        seconds = time.perf_counter() - self._t0
        done = f"{self.n}/{self.total}" if self.total is not None else str(self.n)
        resumed = f", {self._start} done before" if self._start else ""
        extra = f" ({self.postfix})" if self.postfix else ""
        print(f"{self.desc}: {done} {self.unit}s in {seconds:.0f} s{resumed}{extra}", file=sys.stderr, flush=True)
