"""The command line, run in-process through mjdob.cli.main."""
import json

import pytest

from mjdob.cli import main
from mjdob.scenario import load_toml


def test_list_shows_scenarios_with_tags(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "hvac-paper" in out and "[paper, hvac]" in out
    assert main(["list", "--tag", "paper"]) == 0


def test_run_writes_result_and_summary(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "hvac-paper", "--set", "horizon=60", "--out", str(out),
                 "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["spec"]["horizon"] == 60.0
    assert (out / "result.npz").is_file()
    assert "rms_tracking_error" in capsys.readouterr().out


def test_show_and_run_a_toml_file(tmp_path, capsys):
    assert main(["show", "hvac-paper", "--set", "horizon=30"]) == 0
    path = tmp_path / "mine.toml"
    path.write_text(capsys.readouterr().out)
    assert load_toml(path).horizon == 30.0
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 0


@pytest.mark.parametrize("argv, message", [
    (["run", "nope"], "unknown name 'nope'"),
    (["run", "hvac-paper", "--set", "observer.poles=[-1,"], "malformed value"),
    (["run", "hvac-paper", "--set", "horizon"], "expected key=value"),
    (["run", "hvac-paper", "--set", "dt_control=0.25"], "whole multiple"),
    (["run", "/nonexistent/x.toml"], "cannot read"),
])
def test_bad_input_is_one_clear_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("mjdob: error:") and message in err
    assert "Traceback" not in err


def test_failed_run_exits_1_and_keeps_files(tmp_path, capsys):
    out = tmp_path / "f"
    code = main(["run", "hvac-paper", "--set", "horizon=21600", "--set", "dt_control=60",
                 "--set", "dt_physics=60", "--out", str(out), "--quiet"])
    assert code == 1
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"
    assert "failed" in capsys.readouterr().err   # issue 19: a failure goes to stderr
