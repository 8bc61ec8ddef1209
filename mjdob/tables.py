"""Results and sweeps as pandas and xarray objects (extra ``mjdob[notebook]``), labels and
units attached; pandas and xarray are imported here only, when asked for.

* :func:`result_frame`: one run, one row per recorded tick indexed by ``t`` (s), columns
  ``(array, label)`` (``df["x"]["x1"]``); ``df.attrs["units"]`` maps each column to its
  unit, ``attrs`` also holds the scenario name, status, failure and engine.
* :func:`result_dataset`: one ``xarray.DataArray`` per array on dimensions ``t`` and
  ``<array>_signal`` (the labels), with a ``units`` coordinate per signal.

:mod:`mjdob.sweep_table` reads a sweep's ``runs.csv`` the same way. This module imports
nothing of the package but errors (``Result`` calls it lazily: no import cycle).
"""
from __future__ import annotations

import numpy as np

from .errors import ConfigError

_ONE_D = ("t", "event")


def _need(module: str):
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise ConfigError(f"{module} is not installed: pip install 'mjdob[notebook]'") from err


def _columns(res, arrays):
    """(array, labels, units, (T, k) values) for the chosen arrays with columns."""
    names = [a for a in (arrays or res.arrays) if a != "t"]
    unknown = [a for a in names if a not in res.arrays]
    if unknown:
        raise ConfigError(f"arrays: no array {', '.join(unknown)}; arrays: "
                          f"{', '.join(sorted(res.arrays))}")
    out = []
    for name in names:
        a = np.asarray(res.arrays[name])
        if a.ndim == 1:
            a = a[:, None]
        if a.shape[1] == 0 or a.shape[0] != len(res.arrays["t"]):
            continue
        sig = res.signals.get(name)
        labels = sig.labels if sig is not None and len(sig) == a.shape[1] else \
            tuple(f"{name}[{i}]" for i in range(a.shape[1]))
        units = sig.units if sig is not None and len(sig) == a.shape[1] else ("",) * len(labels)
        out.append((name, labels, units, a))
    return out


def _attrs(res) -> dict:
    return {"scenario": res.name, "status": res.status, "failure": res.failure,
            "engine": res.engine}


def result_frame(res, arrays=None):
    """See :meth:`mjdob.results.Result.to_pandas`."""
    pd = _need("pandas")
    cols, data, units = [], [], {}
    for name, labels, us, a in _columns(res, arrays):
        for i, (lab, u) in enumerate(zip(labels, us)):
            cols.append((name, lab))
            data.append(a[:, i])
            units[(name, lab)] = u
    index = pd.Index(np.asarray(res.arrays["t"], float), name="t")
    frame = pd.DataFrame(dict(zip(cols, data)) if cols else {}, index=index)
    frame.columns = pd.MultiIndex.from_tuples(cols, names=["array", "signal"])
    frame.attrs = {**_attrs(res), "units": units, "t_unit": "s"}
    return frame


def result_dataset(res, arrays=None):
    """See :meth:`mjdob.results.Result.to_xarray`."""
    xr = _need("xarray")
    t = np.asarray(res.arrays["t"], float)
    variables = {}
    for name, labels, us, a in _columns(res, arrays):
        dim = f"{name}_signal"
        variables[name] = xr.DataArray(
            a, dims=("t", dim),
            coords={"t": t, dim: list(labels), f"{name}_units": (dim, list(us))},
            attrs={"long_name": _LONG.get(name, name),
                   "units": us[0] if len(set(us)) == 1 else "see the *_units coordinate"})
    ds = xr.Dataset(variables, coords={"t": t})
    ds["t"].attrs["units"] = "s"
    ds.attrs.update(_attrs(res))
    return ds


_LONG = {"x": "true state", "y": "measurement", "u": "input applied",
         "saturated": "input at a limit", "d": "injected disturbance",
         "d_dot": "its analytic time derivative", "w": "true disturbance (nominal units)",
         "w_hat": "disturbance estimate w, w', ...", "x_hat": "observer state estimate",
         "z": "true controlled outputs", "y_ref": "reference", "event": "replans",
         "extra": "plant-specific values", "u_cmd": "input commanded",
         "theta": "drifting true parameters", "plan": "planned flat outputs",
         "deviation": "event test deviation"}
