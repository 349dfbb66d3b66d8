"""gib/progress.py: a bar on a terminal, one line in a log."""
import io
import sys

from gib import progress


def test_quiet_bar_prints_one_line_when_stderr_is_not_a_terminal(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)                  # a StringIO is not a tty
    total = 0
    bar = progress.progress_bar(range(1000), desc="train all", unit="step")
    for n in bar:
        total += n
        bar.set_postfix(loss=f"{n:.1f}")
    assert total == sum(range(1000))
    lines = err.getvalue().splitlines()
    assert len(lines) == 1 and lines[0].startswith("train all: 1000 step in ") and lines[0].endswith("(loss=999.0)")
    bar = progress.progress_bar(total=5, desc="eval", unit="ep")   # the update/close interface
    bar.update(2)
    bar.update(3)
    bar.close()
    bar.close()                                              # a second close prints nothing
    assert err.getvalue().splitlines()[1:] == [err.getvalue().splitlines()[1]]
    assert err.getvalue().splitlines()[1].startswith("eval: 5 ep in ")
    assert "\r" not in err.getvalue()                        # no carriage-return bar updates


def test_terminal_gets_tqdm(monkeypatch):
    class Tty(io.StringIO):
        def isatty(self):
            return True
    monkeypatch.setattr(sys, "stderr", Tty())
    bar = progress.progress_bar(range(3), desc="x")
    assert type(bar).__module__.startswith("tqdm")
    assert list(bar) == [0, 1, 2]
