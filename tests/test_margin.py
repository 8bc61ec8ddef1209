"""Mismatch margins by bisection: the edge it reports is checked by fresh runs on both
sides of it (the requirement holds just inside and is lost just outside)."""
import pytest

import mjdob
from mjdob.cli import main
from mjdob.margin import Requirement, margin

HOUR = 3600.0
#: Fig. 1's specification: x1 within 0.5 K of 20 degC over the last 8 h
FIG1 = Requirement("x", "x1", 0.5, 20.0, 16 * HOUR)


def hvac():
    # a 1-s period: the loop holds to 10 s, and the 24-h runs cost a tenth
    return mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"),
                                 ["dt_control=1.0", "dt_physics=1.0"])


def holds(sc, param, rel):
    return FIG1.holds(mjdob.run(mjdob.apply_overrides(sc, [f"mismatch.{param}={rel!r}"])))


def test_the_reported_edge_holds_inside_and_fails_outside():
    sc = hvac()
    neg, pos = margin(sc, "C2", FIG1, tol=0.01)
    assert -0.9 < neg < 0.0
    assert holds(sc, "C2", neg) and not holds(sc, "C2", neg - 0.01)
    assert pos == 0.9 and holds(sc, "C2", 0.9)  # the + side holds to the searched limit


def test_a_requirement_lost_at_nominal_gives_no_margin():
    tight = Requirement("x", "x1", 1e-6, 20.0, 16 * HOUR)
    assert margin(hvac(), "C2", tight) == (0.0, 0.0)


def test_the_cli_says_it_in_one_line(capsys):
    code = main(["margin", "hvac-paper", "--set", "dt_control=1.0", "--set", "dt_physics=1.0",
                 "--param", "C2", "--array", "x", "--label", "x1", "--bound", "0.5",
                 "--target", "20", "--t-from", str(16 * HOUR), "--tol", "0.02"])
    out = capsys.readouterr().out.strip()
    assert code == 0 and out.count("\n") == 0
    assert "C2 may be off by -2" in out and "max |x1 - 20| over t >= 57600 s exceeds 0.5" in out
    assert main(["margin", "hvac-paper", "--param", "nope", "--label", "x1",
                 "--bound", "0.5"]) == 2
    assert "unknown parameter 'nope'" in capsys.readouterr().err
