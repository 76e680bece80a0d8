"""Progress: a tqdm bar on a terminal, plain lines otherwise, nothing when quiet."""

import io
import re

from bed2d.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_plain_lines_when_not_a_terminal():
    out = io.StringIO()
    p = Progress(stream=out)
    p.start("drops", total=3, unit="drop")
    for _ in range(3):
        p.update(1)
    p.close()
    text = out.getvalue()
    assert "drops: started" in text and "drops: done in" in text and "\r" not in text


def test_bar_with_count_and_rate_on_a_terminal():
    out = Terminal()
    p = Progress(stream=out)
    p.start("drops", total=4, unit="drop")
    p.update(2)
    p._bar.refresh()
    text = out.getvalue()
    p.close()
    assert "drops" in text and "2/4" in text  # count
    assert "drop/s" in text or "s/drop" in text  # rate
    assert re.search(r"\d\d:\d\d<\d\d:\d\d", text), text  # elapsed<remaining: the ETA


def test_quiet_prints_nothing():
    out = Terminal()
    p = Progress(stream=out, quiet=True)
    p.start("drops", total=2)
    p.update(2)
    p.message("hello")
    p.close()
    assert out.getvalue() == ""


def test_plain_progress_line_every_interval(monkeypatch):
    import bed2d.progress as progress
    monkeypatch.setattr(progress, "LOG_EVERY_S", 0.0)  # a line on every update
    out = io.StringIO()
    p = Progress(stream=out)
    p.start("settling 116 grains", total=300, unit="step")
    p.update(100)
    p.update(100)
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == "settling 116 grains: started"
    assert re.fullmatch(r"settling 116 grains: 100/300 step \(\d+ s, about \d+ s left\)", lines[1]), lines
    assert re.fullmatch(r"settling 116 grains: 200/300 step \(\d+ s, about \d+ s left\)", lines[2]), lines
    assert re.fullmatch(r"settling 116 grains: done in \d+\.\d s", lines[3]), lines


def test_the_time_left_is_the_mean_rate_so_far(monkeypatch):
    import bed2d.progress as progress
    clock = iter([0.0, 0.0, 10.0, 40.0])   # start (t0, last), then one update at 10 s, one at 40 s
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    monkeypatch.setattr(progress, "LOG_EVERY_S", 0.0)
    out = io.StringIO()
    p = Progress(stream=out)
    p.start("drops", total=4, unit="drop")
    p.update(1)
    p.update(3)
    lines = out.getvalue().splitlines()
    assert lines[1] == "drops: 1/4 drop (10 s, about 30 s left)"   # 10 s a drop, 3 to go
    assert lines[2] == "drops: 4/4 drop (40 s)"                   # done: nothing left to estimate
