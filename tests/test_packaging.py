"""Packaging (issue 22 item 6): the license file matches the metadata, the type-hint marker
ships, and the core install (what cluster workers get) reaches neither meshcat nor IPython:
its dependency tree is walked through the installed distributions' own metadata."""
from __future__ import annotations

import re
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

import mjdob

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PROJECT = PYPROJECT["project"]


def _name(requirement: str) -> str:
    return re.split(r"[\s\[<>=!~;(]", requirement.strip(), maxsplit=1)[0].lower().replace("_", "-")


def _tree(requirements: list[str]) -> set[str]:
    """Every distribution that ``requirements`` pull in (no extras, environment markers
    that name an extra skipped), as installed here."""
    seen, todo = set(), [_name(r) for r in requirements]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        try:
            reqs = metadata.requires(name) or []
        except metadata.PackageNotFoundError:
            continue
        todo += [_name(r) for r in reqs if "extra" not in r.partition(";")[2]]
    return seen


def test_license_file_is_the_mit_license_the_metadata_names():
    text = (ROOT / "LICENSE").read_text()
    assert PROJECT["license"] == {"text": "MIT"}
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text
    assert "License :: OSI Approved :: MIT License" in PROJECT["classifiers"]


def test_py_typed_ships_as_package_data():
    assert (Path(mjdob.__file__).parent / "py.typed").is_file()
    assert "py.typed" in PYPROJECT["tool"]["setuptools"]["package-data"]["mjdob"]
    assert "Typing :: Typed" in PROJECT["classifiers"] and PROJECT["urls"]


def test_every_package_of_the_source_tree_is_installed():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    src = Path(mjdob.__file__).parent
    found = {"mjdob" + "".join("." + p for p in d.relative_to(src).parts)
             for d in [src, *src.rglob("*")] if (d / "__init__.py").is_file()}
    assert found <= listed, sorted(found - listed)


def test_the_core_install_reaches_no_meshcat_and_no_ipython():
    core = _tree(PROJECT["dependencies"])
    assert "numpy" in core and "mujoco" in core          # the walk sees the installed tree
    assert not core & {"meshcat", "ipython", "jedi", "pyngrok"}, sorted(core)
    viz = _tree(PROJECT["optional-dependencies"]["viz"])
    assert "meshcat" in viz and "ipython" in viz          # the extra is where they went


@pytest.mark.parametrize("argv", [["view", "hvac-paper", "--html", "x.html"],
                                  ["view", "--result", "nowhere"]])
def test_a_missing_viz_extra_is_one_line_naming_it(argv, capsys, monkeypatch, tmp_path):
    from mjdob.cli import main
    monkeypatch.setitem(sys.modules, "meshcat", None)     # 'import meshcat' fails
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == "mjdob: error: view needs meshcat, an optional extra: pip install 'mjdob[viz]'"
    assert not list(tmp_path.iterdir())                   # nothing ran, nothing written


def test_reproduce_without_the_viz_extra_says_so_and_makes_the_rest(capsys, monkeypatch,
                                                                    tmp_path):
    import mjdob.scenarios as registry
    from mjdob.cli import main
    real = registry.get
    monkeypatch.setattr(registry, "get", lambda name: mjdob.apply_overrides(
        real(name), [f"horizon={30 * real(name).dt_control}"]))
    monkeypatch.setitem(sys.modules, "meshcat", None)
    code = main(["reproduce", "--only", "hvac", "--jobs", "1", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "reproduce: the 3D view of each run (view.html) needs meshcat, an optional extra: pip install " \
           "'mjdob[viz]'" in err
    assert (tmp_path / "fig1_hvac.png").is_file() and not list(tmp_path.rglob("view.html"))
