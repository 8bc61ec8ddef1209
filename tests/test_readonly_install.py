"""An install nobody can write to still runs (issue 23, item 5): the wheel in a fresh venv of
the system's python3, its site-packages made read-only, run by an unprivileged user whose
HOME cannot be written. numba then has no cache folder at all, so the kernels compile in
memory (engine "kernel", not an error); with a writable XDG_CACHE_HOME they are cached in
``$XDG_CACHE_HOME/mjdob/numba``.

Slow (a full install and three cold compiles, minutes): deselected by default, run by
``.ci/run`` explicitly. As root (CI) the runs switch to the user ``nobody`` (root ignores
file modes); as any other user they run as that user.
"""
from __future__ import annotations

import json
import os
import pwd
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
#: what the wheel is built from (pyproject.toml's packages, package-dir and readme)
SOURCES = ("pyproject.toml", "README.md", "mjdob", "xml_models", "baselines")
#: the paper scenarios, shortened
RUNS = (("ucat-paper", "horizon=0.5"), ("amb-paper", "horizon=0.02"),
        ("hvac-paper", "horizon=3600"))


def _system_python() -> str | None:
    """The system's python3 (not a pyenv shim under /root, which nobody may enter)."""
    check = "import sys, venv; sys.exit(sys.version_info < (3, 11))"
    for path in ("/usr/bin/python3", "/usr/local/bin/python3", shutil.which("python3")):
        if path and os.access(path, os.X_OK):
            ok = subprocess.run([path, "-c", check], check=False, capture_output=True)
            if ok.returncode == 0:
                return path
    return None


def _as_user() -> list[str]:
    """The command prefix that runs a program as an unprivileged user ([] when this test is
    unprivileged itself); skips with the reason when there is none."""
    if os.geteuid() != 0:
        return []
    try:
        user = pwd.getpwnam("nobody")
    except KeyError:
        pytest.skip("running as root and there is no user 'nobody' to switch to")
    if shutil.which("setpriv"):
        return ["setpriv", f"--reuid={user.pw_uid}", f"--regid={user.pw_gid}",
                "--clear-groups", "--"]
    if shutil.which("runuser"):
        return ["runuser", "-u", "nobody", "--"]
    pytest.skip("running as root and neither setpriv nor runuser can switch to 'nobody'")


def _run(argv, timeout, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(argv, check=False, capture_output=True, text=True, timeout=timeout,
                          **kw)
    assert proc.returncode == 0, f"{argv}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def install():
    """(venv, work folder) of the wheel installed read-only; removed afterwards."""
    python, as_user = _system_python(), _as_user()
    if python is None:
        pytest.skip("no system python3 >= 3.11 with venv")
    work = Path(tempfile.mkdtemp(prefix="mjdob-readonly-"))
    work.chmod(0o755)   # pytest's tmp_path is 0700: the unprivileged user could not enter
    try:
        src = work / "src"   # a copy: building writes build/ and *.egg-info into it
        src.mkdir()
        junk = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
        for name in SOURCES:
            if (ROOT / name).is_dir():
                shutil.copytree(ROOT / name, src / name, ignore=junk)
            else:
                shutil.copy2(ROOT / name, src / name)
        _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w",
              str(work / "dist"), str(src)], 600)
        wheel = next((work / "dist").glob("mjdob-*.whl"))
        venv = work / "venv"
        _run([python, "-m", "venv", str(venv)], 300)
        _run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", str(wheel)],
             1800)
        _run(["chmod", "-R", "a-w", str(venv)], 60)
        home = work / "home"   # HOME exists but cannot be written
        home.mkdir(mode=0o555)
        home.chmod(0o555)
        yield venv, work, as_user
    finally:
        subprocess.run(["chmod", "-R", "u+w", str(work)], check=False, capture_output=True)
        shutil.rmtree(work, ignore_errors=True)


def _env(work: Path, venv: Path, **extra) -> list[str]:
    """``env -i`` and a minimal environment: no NUMBA_CACHE_DIR, XDG_CACHE_HOME or cache."""
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(work / "home"),
           "LANG": "C.UTF-8", "MPLBACKEND": "Agg", **extra}
    return ["env", "-i", *(f"{k}={v}" for k, v in env.items())]


def _writable_folder(work: Path, name: str) -> Path:
    folder = work / name
    folder.mkdir()
    folder.chmod(0o777)   # the unprivileged user writes here (results, a cache)
    return folder


def test_a_read_only_install_runs_the_paper_scenarios_as_an_unprivileged_user(install):
    venv, work, as_user = install
    out = _writable_folder(work, "out")
    env = _env(work, venv)
    probe = ("import os, mjdob.kernels as k; from mjdob.kernels import jitcache; "
             "print(os.access(os.path.dirname(k.__file__), os.W_OK), "
             "os.access(os.path.expanduser('~'), os.W_OK), jitcache.cache_choice())")
    seen = _run([*as_user, *env, str(venv / "bin" / "python"), "-c", probe], 120, cwd=out)
    assert seen.stdout.split() == ["False", "False", "(False,", "None)"], seen.stdout
    for name, setting in RUNS:
        proc = _run([*as_user, *env, str(venv / "bin" / "mjdob"), "run", name, "--set",
                     setting, "--out", str(out / name)], 900, cwd=out)
        summary = json.loads((out / name / "summary.json").read_text())
        assert summary["status"] == "ok" and summary["engine"] == "kernel", proc.stderr
        assert "Traceback" not in proc.stderr, proc.stderr


def test_a_writable_user_cache_folder_keeps_the_compiled_kernel(install):
    venv, work, as_user = install
    out, cache = _writable_folder(work, "out-cached"), _writable_folder(work, "xdg-cache")
    env = _env(work, venv, XDG_CACHE_HOME=str(cache))
    argv = [*as_user, *env, str(venv / "bin" / "mjdob"), "run", "hvac-paper", "--set",
            "horizon=3600", "--out", str(out / "h")]
    _run(argv, 900, cwd=out)
    assert list((cache / "mjdob" / "numba").rglob("*.nbi")), "nothing cached"
    again = _run(argv + ["--force"], 900, cwd=out)   # the same folder: replace it
    assert "compiling" not in again.stderr, again.stderr   # loaded from the cache
    assert json.loads((out / "h" / "summary.json").read_text())["engine"] == "kernel"
