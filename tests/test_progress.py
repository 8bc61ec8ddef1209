"""The progress layer (mjdob.progress) and the mjdob logger (mjdob.log): counts, rate and
time left computed from the updates made (a fake clock, so no test depends on the machine's
speed), "?" before any data, whole flushed lines off a terminal, runs of mjdob.run and
run_batch counted on the current bar, and -v / -q on the logger."""
from __future__ import annotations

import io
import logging

import pytest

import mjdob
from mjdob import progress
from mjdob.log import cli_logging


class Clock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


class TTY(io.StringIO):
    def isatty(self):
        return True


def timed_bar(stream, total, monkeypatch, **kw):
    clock = Clock()
    monkeypatch.setenv("COLUMNS", "200")          # the whole line, not cut at 80
    monkeypatch.setattr("tqdm.std.time", clock)   # tqdm's start time and its updates
    b = progress.bar("sweep", total, stream=stream, **kw)
    b._bar._time = clock
    return b, clock


def test_terminal_line_has_question_marks_before_data_then_the_measured_rate(monkeypatch):
    s = TTY()
    b, clock = timed_bar(s, 40, monkeypatch)
    first = s.getvalue()
    assert "0/40 runs" in first and "? left" in first and "?run/s" in first
    clock.now += 5.0
    b.update(10)             # 10 runs in 5 s: 2 runs/s, 30 left: 15 s
    b._bar.refresh()
    last = s.getvalue().split("\r")[-1]
    assert "10/40 runs" in last and "2.00run/s" in last and "00:15 left" in last, last
    b.close()


def test_a_kept_first_count_is_not_a_rate(monkeypatch):
    s = TTY()
    b, clock = timed_bar(s, 100, monkeypatch, first_is_kept=True)
    b(60, 100)               # a --resume kept 60 runs
    clock.now += 4.0
    b(68, 100)               # 8 new runs in 4 s: 2 runs/s (not 68 / 4), 32 left: 16 s
    b._bar.refresh()
    last = s.getvalue().split("\r")[-1]
    assert "68/100" in last and "2.00run/s" in last and "00:16 left" in last, last
    b.close()


def test_off_a_terminal_whole_lines_and_nothing_for_a_short_command(monkeypatch):
    quiet = io.StringIO()
    with progress.bar("sweep", 10, stream=quiet) as b:
        b.update(10)
    assert quiet.getvalue() == ""                 # done within LOG_EVERY: no line
    monkeypatch.setattr(progress, "LOG_EVERY", 0.0)
    s = io.StringIO()
    with progress.bar("sweep", 10, stream=s) as b:
        for _ in range(10):
            b.update(1)
    text = s.getvalue()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    assert lines[-1].startswith("sweep: 10/10 runs (100%)")
    assert len(lines) == len(set(lines))           # tqdm's repeat at close dropped


def test_an_interrupted_bar_writes_no_final_line(monkeypatch):
    monkeypatch.setattr(progress, "LOG_EVERY", 0.0)
    s = io.StringIO()
    with pytest.raises(KeyboardInterrupt), progress.bar("sweep", 10, stream=s) as b:
        b.update(3)
        raise KeyboardInterrupt
    assert "10/10" not in s.getvalue()


def test_runs_of_run_and_run_batch_count_on_the_current_bar_only():
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), ["horizon=3600"])
    counted = progress.Bar("x", None, enabled=False)
    seen = []
    counted.update = seen.append                  # what the library reports
    with counted.current():
        mjdob.run(sc)
        mjdob.run_batch([sc, mjdob.apply_overrides(sc, ["seed=1"]),
                         mjdob.apply_overrides(sc, ["horizon=1800"])])
    assert sum(seen) == pytest.approx(4.0)        # 1 run + 3 batch members, in fractions
    assert not progress.active()
    seen.clear()
    mjdob.run(sc)                                 # no current bar: nothing counted
    assert seen == []


def test_cli_logging_levels_and_a_library_user_capturing_messages(capsys, caplog):
    log = logging.getLogger("mjdob.sweep")
    for verbosity, shown in ((-1, ["warn"]), (0, ["info", "warn"]),
                             (1, ["debug", "info", "warn"])):
        with cli_logging(verbosity):
            log.debug("debug")
            log.info("info")
            log.warning("warn")
        assert capsys.readouterr().err.split() == shown
    # outside the CLI: nothing printed, and logging captures it as usual
    with caplog.at_level(logging.INFO, logger="mjdob"):
        log.info("planning 1,000 runs")
    assert capsys.readouterr().err == ""
    assert [r.getMessage() for r in caplog.records] == ["planning 1,000 runs"]


def test_the_cli_makes_stdout_line_buffered_for_the_call(monkeypatch, capsys):
    import sys

    from mjdob import cli
    seen = []
    monkeypatch.setattr(cli, "cmd_list", lambda args: seen.append(sys.stdout.line_buffering)
                        or 0)
    was = sys.stdout.line_buffering
    assert cli.main(["list"]) == 0
    assert seen == [True] and sys.stdout.line_buffering == was


def test_global_q_is_a_commands_quiet(monkeypatch):
    from mjdob import cli
    seen = []
    monkeypatch.setattr(cli, "cmd_run", lambda args: seen.append(args.quiet) or 0)
    cli.main(["-q", "run", "hvac-paper"])
    cli.main(["run", "hvac-paper"])
    cli.main(["-v", "run", "hvac-paper", "--quiet"])
    assert seen == [True, False, False]


def test_a_log_gets_a_line_while_nothing_finishes(monkeypatch):
    """A kernel compiling or a long batch: the bar still writes its (unchanged) count at
    LOG_EVERY, so a log shows the command alive; the count is the one of the updates."""
    import threading
    monkeypatch.setattr(progress, "LOG_EVERY", 0.05)
    s = io.StringIO()
    wrote = threading.Event()

    class Seen(io.StringIO):
        def write(self, text):
            s.write(text)
            if "runs" in text:
                wrote.set()
            return len(text)
    with progress.bar("reproduce", 9, stream=Seen()) as b:
        b.update(2)
        assert wrote.wait(30)          # the heartbeat's line; no update made it
    assert "2/9 runs" in s.getvalue().splitlines()[0]
