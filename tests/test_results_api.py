"""The notebook side of Result and the metrics: short repr, HTML table, signals in dir(),
labelled metric functions, pandas/xarray exports and read_sweep, checked against the
recorded arrays themselves."""
import inspect

import numpy as np
import pytest

import mjdob
from mjdob import metrics, sweep
from mjdob.errors import ConfigError


@pytest.fixture(scope="module")
def res():
    sc = mjdob.apply_overrides(mjdob.get_scenario("amb-paper"), ["horizon=0.05"])
    return mjdob.run(sc, engine="numpy")


def test_repr_is_short_and_says_what_the_run_is(res):
    text = repr(res)
    assert len(text) < 1000 and text.count("\n") < 10
    assert "'amb-paper'" in text and "ok" in text and f"{len(res.t)} rows" in text
    rms = res.metrics["rms_tracking_error"]
    assert f"{rms['x1']:.4g}" in text and "x[x1, x2, x3, x4]" in text
    html = res._repr_html_()
    assert html.count("<tr>") == len(res.arrays) + 1 + 3 and "<table>" in html


def test_signals_are_in_dir(res):
    names = dir(res)
    assert set(res.arrays) <= set(names) and "event_times" in names and "to_pandas" in names


def test_metric_functions_are_labelled_like_r_metrics(res):
    for name, fn in metrics.ALL.items():
        got = fn(res)
        stored = res.metrics[name]
        assert got.labels == stored.labels and got.units == stored.units, name
        np.testing.assert_array_equal(np.asarray(got, float), np.asarray(stored, float))
    m = metrics.rms_tracking_error(res)
    e = res.z[:, 0] - res.y_ref[:, 0]             # the closed form of an RMS
    assert m["x1"] == np.sqrt(np.mean(e ** 2)) and m.units == ("m", "Wb")
    assert type(m * 2) is np.ndarray               # arithmetic drops the labels
    with pytest.raises(KeyError, match="signals: x1, x4"):
        m["x9"]


def test_to_pandas_is_the_arrays_with_units(res):
    pd = pytest.importorskip("pandas")
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame) and df.index.name == "t"
    np.testing.assert_array_equal(df.index.to_numpy(), res.t)
    for name in ("x", "w_hat", "u"):
        for i, lab in enumerate(res.signals[name].labels):
            np.testing.assert_array_equal(df[(name, lab)].to_numpy(), res.arrays[name][:, i])
            assert df.attrs["units"][(name, lab)] == res.signals[name].units[i]
    assert df.attrs["status"] == "ok" and df.attrs["scenario"] == "amb-paper"
    assert list(res.to_pandas(["z"]).columns) == [("z", lab) for lab in res.signals["z"].labels]
    with pytest.raises(ConfigError, match="no array nope"):
        res.to_pandas(["nope"])


def test_to_xarray_is_the_arrays_with_units(res):
    pytest.importorskip("xarray")
    ds = res.to_xarray()
    np.testing.assert_array_equal(ds["x"].to_numpy(), res.x)
    assert list(ds["x_signal"].values) == list(res.signals["x"].labels)
    assert list(ds["x_units"].values) == list(res.signals["x"].units)
    assert ds["t"].attrs["units"] == "s" and ds.attrs["engine"] == "numpy"
    np.testing.assert_array_equal(ds["w"].sel(w_signal=res.signals["w"].labels[0]),
                                  res.w[:, 0])


def test_read_sweep_is_runs_csv_with_units(tmp_path):
    pytest.importorskip("pandas")
    spec = sweep.spec_from_dict({"base": "amb-paper", "replicates": 2,
                                 "set": {"horizon": 0.02},
                                 "grid": {"controller.use_estimate": ["none", "continuous"]},
                                 "random": {"mismatch.m": {"dist": "uniform",
                                                           "low": -0.1, "high": 0.1}}})
    rows = sweep.read_runs(sweep.run_sweep(spec, tmp_path, jobs=1))
    df = mjdob.read_sweep(tmp_path)
    assert len(df) == len(rows) == 4
    key = next(k for k in rows[0] if k.startswith("rms_tracking_error.x1 ["))
    base, unit = key[:-1].rsplit(" [", 1)
    np.testing.assert_array_equal(df[base].to_numpy(), [r[key] for r in rows])
    assert df.attrs["units"][base] == unit == "m"
    assert df.attrs["units"]["mismatch.m"].startswith("1")
    assert list(df["controller.use_estimate"]) == [r["controller.use_estimate"] for r in rows]
    with pytest.raises(mjdob.ResultError):
        mjdob.read_sweep(tmp_path / "missing")


@pytest.mark.parametrize("fn", ["run", "run_batch", "get_scenario", "nominal_nlsys",
                                "read_sweep"])
def test_top_level_functions_have_real_signatures_and_numpydoc(fn):
    f = getattr(mjdob, fn)
    params = inspect.signature(f).parameters
    assert not any(p.kind is p.VAR_KEYWORD for p in params.values())
    doc = inspect.getdoc(f)
    assert "Parameters\n----------" in doc and "Returns\n-------" in doc
    for name in params:
        assert f"{name} :" in doc, f"{fn}: {name} not documented"
