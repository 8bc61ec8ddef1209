"""Scenario spec: registry, TOML round trip, --set overrides and the errors for bad input."""
import math
import numpy as np

import pytest

import mjdob
from mjdob.errors import ConfigError
from mjdob.scenario import apply_overrides, dumps_toml, from_spec, load_toml, save_toml
from mjdob.scenarios import names
from mjdob.sim import build


def spec(name="hvac-paper"):
    return mjdob.get_scenario(name).to_dict()


def test_registry_lists_paper_scenarios_with_tags():
    assert {"hvac-paper", "hvac-paper-nodob"} <= set(names("paper"))
    assert all("paper" in mjdob.get_scenario(n).tags for n in names("paper"))


def test_unknown_scenario_names_the_known_ones():
    with pytest.raises(ConfigError, match="unknown name 'nope'.*hvac-paper"):
        mjdob.get_scenario("nope")


@pytest.mark.parametrize("name", names())
def test_toml_round_trip_is_exact(name, tmp_path):
    sc = mjdob.get_scenario(name)
    save_toml(sc, tmp_path / "s.toml")
    back = load_toml(tmp_path / "s.toml")
    assert back == sc
    assert back.to_dict() == sc.to_dict()


def test_set_overrides_nested_fields_and_lists():
    sc = apply_overrides(mjdob.get_scenario("hvac-paper"),
                         ["observer.poles=[-0.01,-0.02,-0.03]", "seed=7", "mismatch.C2=0.2",
                          "disturbances.1.value=0.001", "controller.use_estimate=none"])
    assert sc.observer.poles == (-0.01, -0.02, -0.03)
    assert sc.seed == 7
    assert sc.true_params().C2 == pytest.approx(sc.params.C2 * 1.2)
    assert sc.disturbances[1].value == 0.001
    assert sc.controller.use_estimate == "none"


@pytest.mark.parametrize("override, message", [
    ("observer.type=magic", r"observer.type: unknown value 'magic'; allowed: bdo, eso, none"),
    ("params.C1=nan", r"params.C1: must be finite"),
    ("params.C1=inf", r"params.C1: must be finite"),
    ("params.C1=-1", r"params.C1: must be > 0"),
    ("params.bogus=1", r"params: unknown field\(s\) bogus; allowed: .*C1"),
    ("horizon=0", r"horizon: must be > 0"),
    ("dt_control=-0.1", r"dt_control: must be > 0"),
    ("dt_physics=0", r"dt_physics: must be > 0"),
    ("dt_control=0.15", r"dt_control: must be a whole multiple of dt_physics"),
    ("observer.poles=[-1, -2", r"--set: malformed value"),
    ("observer.poles=[1,2,3]", r"negative real part"),
    ("nofield=1", r"--set: unknown field 'nofield'"),
    ("controller.use_estimate=sometimes", r"use_estimate"),
    ("mismatch.Ts=-1.5", r"mismatch.Ts: relative error must be > -1"),
    ("mismatch.x0=0.1", r"mismatch: unknown value 'x0'"),
    ("seed=1.5", r"seed: expected a whole number"),
    ("plant=submarine", r"plant: unknown value 'submarine'; allowed: .*hvac"),
    ("noise=[0.1, -1]", r"noise: standard deviations must be >= 0"),
    ("disturbances.0.kind=gust", r"disturbances\[0\].kind: unknown value 'gust'"),
    ("disturbances.0.channel=heat", r"disturbances\[0\].channel: unknown value 'heat'; "
                                    r"allowed: w"),
    ("disturbances.9.value=1", r"index must be 0..2"),
    ("observer.x0=[1, 2]", r"observer.x0: expected 3 values"),
])
def test_bad_input_gives_a_clear_error(override, message):
    with pytest.raises(ConfigError, match=message):
        sc = apply_overrides(mjdob.get_scenario("hvac-paper"), [override])
        build(sc)  # some checks need the components (channels, x0 sizes)


def test_unobservable_eso_is_refused_naming_the_rank():
    # Without the room-air measurement coupling to the load... simplest: order-2 ESO on a
    # model whose second disturbance derivative is invisible is still observable, so use
    # a zero air-to-wall coupling that cuts x2 off from the output.
    sc = apply_overrides(mjdob.get_scenario("hvac-paper"), ["params.R=1e12"])
    with pytest.raises(ConfigError, match=r"not observable: observability matrix has rank \d"):
        build(sc)


def test_malformed_toml_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("name = 'x'\nplant = [\n")
    with pytest.raises(ConfigError, match=r"bad.toml: malformed TOML"):
        load_toml(path)


def test_missing_toml_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_toml(tmp_path / "absent.toml")


def test_unknown_top_level_field_in_file(tmp_path):
    text = dumps_toml(mjdob.get_scenario("hvac-paper")) + "\ncolour = 'red'\n"
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(ConfigError, match="unknown field\\(s\\) colour"):
        load_toml(tmp_path / "s.toml")


def test_scenario_is_frozen():
    sc = mjdob.get_scenario("hvac-paper")
    with pytest.raises(Exception):
        sc.horizon = 5.0
    with pytest.raises(TypeError):
        sc.mismatch["C1"] = 0.1


def test_ticks_and_substeps():
    sc = from_spec({**spec(), "horizon": 10.0, "dt_control": 0.5, "dt_physics": 0.1})
    assert sc.substeps == 5 and sc.n_ticks == 20
    assert math.isclose(sc.dt_control / sc.dt_physics, 5)


def test_with_values_is_apply_overrides_without_the_text():
    """The typed form the package uses inside: the same scenario as the --set strings, for
    floats, lists, strings and a new list item; the same checks and errors."""
    from mjdob.scenario import with_values
    sc = mjdob.get_scenario("ucat-paper")
    values = {"mismatch.a22": 0.1 / 3, "observer.poles": [-7.25], "observer.form": "current",
              "seed": 7, "disturbances.1": {"kind": "constant", "channel": "wrench",
                                            "value": [0.1, 0.0, 0.0]}}
    sets = ["mismatch.a22=0.03333333333333333", "observer.poles=[-7.25]",
            "observer.form='current'", "seed=7",
            "disturbances.1={kind='constant', channel='wrench', value=[0.1, 0.0, 0.0]}"]
    assert with_values(sc, values) == mjdob.apply_overrides(sc, sets)
    assert with_values(sc, {"mismatch.a22": np.float64(0.5)}).mismatch["a22"] == 0.5
    with pytest.raises(ConfigError, match="unknown field 'nope'"):
        with_values(sc, {"nope": 1})
    with pytest.raises(ConfigError, match="observer.form"):
        with_values(sc, {"observer.form": "sideways"})
