"""Progress bars that draw on a terminal and stay quiet in a log.

tqdm on a terminal; where stderr is a file or a pipe (make's logs, nohup), no bar updates at all,
only one line when the bar closes: "<desc>: <n> <unit> in <seconds> s (<last postfix>)".
"""
from __future__ import annotations

import sys
import time


class _Quiet:
    """tqdm's interface (iteration, update, set_postfix, close) with one line at the end."""

    def __init__(self, iterable=None, total=None, desc="", unit="it", **_):
        self.iterable, self.total, self.desc, self.unit = iterable, total, desc, unit
        self.n, self.postfix, self.t0, self.closed = 0, "", time.time(), False

    def __iter__(self):
        for item in self.iterable:
            yield item
            self.n += 1
        self.close()

    def update(self, n=1):
        self.n += n

    def set_postfix(self, **kw):
        self.postfix = ", ".join(f"{k}={v}" for k, v in kw.items())

    def close(self):
        if not self.closed:
            self.closed = True
            print(f"{self.desc}: {self.n} {self.unit} in {time.time() - self.t0:.0f} s"
                  + (f" ({self.postfix})" if self.postfix else ""), file=sys.stderr, flush=True)


def progress_bar(iterable=None, **kw):
    """tqdm(iterable, **kw) when stderr is a terminal, else a bar that prints one line when it closes."""
    if sys.stderr.isatty():
        from tqdm import tqdm

        return tqdm(iterable, **kw)
    return _Quiet(iterable, **kw)
