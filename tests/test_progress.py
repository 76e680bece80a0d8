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
    assert re.fullmatch(r"settling 116 grains: 100/300 step \(\d+ s\)", lines[1]), lines
    assert re.fullmatch(r"settling 116 grains: 200/300 step \(\d+ s\)", lines[2]), lines
    assert re.fullmatch(r"settling 116 grains: done in \d+\.\d s", lines[3]), lines
