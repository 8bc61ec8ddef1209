"""Side-by-side observer comparison on common random numbers (``mjdob compare-observers``).

One plant, one disturbance set, one seed: the scenario is run with each observer variant
the plant supports — the generalized BDO (4) of order k = 1, 2, 3 and the ESO (22)-(23),
each in the ``predictive`` and the ``current`` discrete form (docs/SAMPLING.md) — and every
variant sees the same disturbance realization and the same sensor-noise draws (the
streams are seeded by the scenario alone). Per variant three runs:

- **base**: the scenario without sensor noise;
- **noisy**: the same with white sensor noise of std ``sigma`` on one measured output;
- **step**: the base disturbances plus a step of size ``Delta`` on the plant's first
  disturbance channel, applied from tick ``k_s`` (the middle of the run) on.

Differences of runs with common random numbers isolate one effect: ``noisy - base`` is
the estimate's response to the sensor noise alone, ``step - base`` its response to the
step alone. The measures (per disturbance channel i, rows with ``t >= t_from``, where
``t_from`` skips the initial transient; definitions also in :data:`DEFINITIONS`):

- ``rms``: ``sqrt(mean((w_hat_i - w_i)^2))`` over the base run;
- ``lag``: the delay tau at the first maximum (from tau = 0 on, either way) of the
  correlation coefficient of ``w_i(t)`` with ``w_hat_i(t + tau)`` over the base run (whole
  rows, refined by a parabola through the peak and its neighbours); for a sine, the
  phase lag over omega; negative when the estimate leads;
- ``t63``: the time from the step until ``dw_hat_i = (step - base) w_hat_i`` first
  reaches ``1 - 1/e`` (63.2 %) of the step ``Delta_i`` (the ``dw_i`` at the step tick);
- ``overshoot``: ``max (dw_hat_i - dw_i) sign(Delta_i) / |Delta_i|`` after the step, 0
  when the estimate never passes the truth (the peaking of the estimate's step response);
- ``noise_gain``: ``std(w_hat_i(noisy) - w_hat_i(base)) / sigma`` (units of w per unit of
  the noisy output): how much of the sensor noise reaches the estimate.

The BDO of order k gets the scenario's observer poles, the first k of them (slowest
first), continued geometrically with the ratio of the last two (x4 from one pole); the
ESO the scenario's poles when the scenario runs one, else ``n + rho`` poles spread from the
slowest. Each form takes its default hold, except the form the scenario itself runs,
which keeps the scenario's hold. A variant the plant or its controller refuses is listed
as skipped with the reason (e.g. the HVAC controller needs the ESO; a BDO needs the full
state measured).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError

#: the written definitions of the measures (the markdown table's legend)
DEFINITIONS = {
    "rms": "RMS of w_hat - w over the base run (t >= t_from)",
    "lag": "delay tau at the first maximum (from tau = 0 on) of the correlation coefficient "
           "of w(t) and w_hat(t + tau) over the base run (t >= t_from), parabola-refined; "
           "< 0: the estimate leads",
    "t63": "time from the step until the estimate's step response (step run - base run) "
           "first reaches 1 - 1/e of the step",
    "overshoot": "largest excess of the estimate's step response over the true one after "
                 "the step, in % of the step (0: it never passes the truth)",
    "noise_gain": "std of w_hat(noisy run) - w_hat(base run) over t >= t_from, divided by "
                  "the sensor noise std sigma",
}
ORDERS = (1, 2, 3)
#: the default step, relative to the largest |d| of the base run: small, so that the loop
#: stays in its linear range (a full-size step on amb-paper-nodob lands the rotor)
STEP_FRACTION = 0.1
FORMS = ("predictive", "current")


# ---- the measures ------------------------------------------------------------------------
def rms(error) -> float:
    """Root mean square of ``error`` (1-D)."""
    e = np.asarray(error, float)
    return float(np.sqrt(np.mean(e ** 2))) if e.size else math.nan


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    sa, sb = a.std(), b.std()
    return float(np.mean((a - a.mean()) * (b - b.mean())) / (sa * sb)) if sa > 0 and sb > 0 \
        else math.nan


def _first_max(w: np.ndarray, w_hat: np.ndarray, M: int) -> tuple[float, float]:
    """(m + parabola shift, peak) at the first local maximum over m = 0..M of the
    correlation coefficient of ``w[j]`` and ``w_hat[j + m]``."""
    n = len(w)
    c = [_corr(w, w_hat)]
    j = 0
    for m in range(1, M + 1):
        c.append(_corr(w[:n - m], w_hat[m:]))
        if not c[m] >= c[j]:      # decreasing (or undefined): j is the first maximum
            break
        j = m
    shift = 0.0
    if 0 < j < len(c) - 1 and math.isfinite(c[j + 1]):
        den = c[j - 1] - 2 * c[j] + c[j + 1]
        if den < 0:
            shift = 0.5 * (c[j - 1] - c[j + 1]) / den
    return j + shift, c[j]


def lag(w, w_hat, dt: float, max_lag: int | None = None) -> float:
    """Delay (s) of ``w_hat`` behind ``w``: the shift m (in samples, times ``dt``) at the
    first local maximum of the correlation coefficient of ``w[j]`` and ``w_hat[j + m]``
    from m = 0 on (the nearest alignment; for a periodic w the later maxima are the same
    one a period on), refined by the parabola through it and its neighbours; negative
    (the estimate leads) when the correlation falls from m = 0 on and rises the other
    way. Searched up to ``max_lag`` samples (default a quarter of them); nan when either
    signal is constant."""
    w, w_hat = np.asarray(w, float), np.asarray(w_hat, float)
    n = len(w)
    M = min(n - 3, max(2, n // 4 if max_lag is None else max_lag))
    c0, cp, cm = _corr(w, w_hat), _corr(w[:-1], w_hat[1:]), _corr(w[1:], w_hat[:-1])
    if not math.isfinite(c0):
        return math.nan
    if c0 >= cp and c0 >= cm:          # within a sample of 0: the parabola alone
        den = cm - 2 * c0 + cp
        return (0.5 * (cm - cp) / den if den < 0 else 0.0) * dt
    if cp > c0:
        return _first_max(w, w_hat, M)[0] * dt
    return -_first_max(w_hat, w, M)[0] * dt   # the estimate ahead of w


def step_response(t, dw, dw_hat, i_step: int) -> tuple[float, float]:
    """(t63, overshoot) of the estimate's response ``dw_hat`` to a step whose true
    response is ``dw`` (1-D, one channel), the step at row ``i_step``: see the module
    docstring. nan when the step is 0 or 63 % is never reached (t63)."""
    t, dw, dw_hat = np.asarray(t, float), np.asarray(dw, float), np.asarray(dw_hat, float)
    delta = dw[i_step]
    if not delta:
        return math.nan, math.nan
    sgn = np.sign(delta)
    resp = sgn * dw_hat[i_step:] / abs(delta)
    hit = np.flatnonzero(resp >= 1 - math.exp(-1))
    t63 = float(t[i_step + hit[0]] - t[i_step]) if hit.size else math.nan
    over = float(np.max(sgn * (dw_hat[i_step:] - dw[i_step:])) / abs(delta))
    return t63, over if over > 1e-9 else 0.0   # rounding of an estimate that never passes


def noise_gain(w_hat_noisy, w_hat_base, sigma: float) -> float:
    """``std(w_hat_noisy - w_hat_base) / sigma``."""
    d = np.asarray(w_hat_noisy, float) - np.asarray(w_hat_base, float)
    return float(np.std(d) / sigma) if d.size else math.nan


# ---- the variants ------------------------------------------------------------------------
@dataclass(frozen=True)
class Variant:
    """One observer design: its label and its ``observer`` table."""

    label: str
    observer: dict


def _slowest_first(poles) -> list[float]:
    p = [complex(x) for x in poles]
    if any(abs(x.imag) > 0 for x in p):
        raise ConfigError("compare-observers: the scenario's observer poles must be real "
                          f"to derive the other designs from them, got {list(poles)}")
    return sorted((x.real for x in p), key=abs, reverse=False)


def bdo_poles(base, k: int) -> list[float]:
    """The first k of ``base`` (slowest first), continued geometrically."""
    p = _slowest_first(base)
    if not p:
        raise ConfigError("compare-observers: the scenario's observer has no poles to "
                          "derive the designs from")
    ratio = p[-1] / p[-2] if len(p) > 1 else 4.0
    while len(p) < k:
        p.append(p[-1] * ratio)
    return p[:k]


def variants(scenario, n: int, rho: int) -> list[Variant]:
    """BDO k = 1, 2, 3 and the ESO, each form (module docstring); ``n``, ``rho``: the
    nominal model's state and disturbance sizes."""
    obs = scenario.observer
    base = list(obs.poles)

    def hold(kind, form):   # the scenario's own hold where it runs this very form
        return {"hold": obs.hold} if (obs.type, obs.form) == (kind, form) and obs.hold else {}
    out = []
    for k in ORDERS:
        for form in FORMS:
            out.append(Variant(f"BDO k={k} {form}", {
                "type": "bdo", "order": k, "poles": bdo_poles(base, k), "form": form,
                **hold("bdo", form)}))
    if obs.type == "eso":
        eso = {"type": "eso", "order": obs.order, "poles": base,
               **({"x0": list(obs.x0)} if obs.x0 is not None else {})}
    else:
        p0 = bdo_poles(base, 1)[0]
        eso = {"type": "eso", "order": 1, "poles": [p0 * (1 + 0.25 * i) for i in range(n + rho)]}
    for form in FORMS:
        out.append(Variant(f"ESO {form}", {**eso, "form": form, **hold("eso", form)}))
    return out


# ---- the runs ------------------------------------------------------------------------------
def _with(scenario, **spec):
    from .scenario import from_spec
    return from_spec({**scenario.to_dict(), **spec})


def _check(sc) -> str:
    """'' when the scenario builds, else the refusal."""
    from .sim import build
    try:
        parts = build(sc)
    except ConfigError as err:
        return str(err)
    parts.plant.close()
    return ""


def compare(scenario, sigma: float | None = None, noise_on: str | None = None,
            step=None, t_from: float | None = None, log=None, only=None) -> dict:
    """Run every supported variant three times (module docstring) and measure.

    Parameters
    ----------
    scenario : Scenario
        Plant, disturbances, controller and seed shared by every variant; its own sensor
        noise is replaced (none in base and step runs).
    sigma : float, optional
        Sensor noise std on output ``noise_on`` (its unit); default 1e-3 of the largest
        ``|y|`` of that output in the base run of the first variant.
    noise_on : str, optional
        The noisy output's label (default: the first measured output).
    step : float or sequence, optional
        Step size per signal of the plant's first disturbance channel (its units);
        default :data:`STEP_FRACTION` of the largest ``|d|`` of each signal in that base
        run (1 where it is 0).
    t_from : float, optional
        Start of the measured window, s (default 10 % of the horizon).
    only : sequence of str, optional
        Labels of the variants to run (e.g. ``["BDO k=1 predictive"]``); default all.

    Returns
    -------
    dict
        ``rows`` (label, observer table, status and per-channel measures), ``skipped``
        (label, reason), ``settings`` and, for the figure, ``series``.
    """
    from .batch import run_batch
    from .sim import build
    from .validation import check_choice
    if sigma is not None and not sigma > 0:
        raise ConfigError(f"compare-observers --noise: must be > 0, got {sigma}")
    if t_from is not None and not 0 <= t_from < scenario.horizon - scenario.dt_control:
        raise ConfigError(f"compare-observers --t-from: the measured window would hold no "
                          f"row; allowed: 0 <= t_from < horizon - dt_control = "
                          f"{scenario.horizon - scenario.dt_control:g} s, got {t_from:g}")
    clean = _with(scenario, noise=[])
    parts = build(clean)
    parts.plant.close()
    outputs = parts.plant.output_signals.labels
    noise_on = noise_on or outputs[0]
    check_choice("compare-observers --noise-on", noise_on, outputs)
    j = outputs.index(noise_on)
    channel = parts.plant.channels[0]
    rho = len(parts.nominal.disturbance)
    runnable, skipped = _supported(clean, variants(scenario, len(parts.nominal.state), rho),
                                   only)
    if log:
        log(f"{len(runnable)} variants, 3 runs each; skipped: "
            f"{', '.join(s['label'] for s in skipped) or 'none'}")
    bases = run_batch([_with(clean, observer=v.observer) for v in runnable])
    ref = next((r for r in bases if r.ok), bases[0])
    if sigma is None:
        peak = float(np.max(np.abs(np.asarray(ref.y, float)[:, j]))) if len(ref.t) else 0.0
        sigma = 1e-3 * peak if peak > 0 else 1e-6
    d_cols = _channel_columns(parts.plant, channel.name)
    if step is None:
        peak = np.max(np.abs(np.asarray(ref.d, float)[:, d_cols]), axis=0)
        step = np.where(peak > 0, STEP_FRACTION * peak, 1.0)
    step = np.broadcast_to(np.asarray(step, float), (len(d_cols),)).tolist()
    k_s = scenario.n_ticks // 2
    # half a physics step before tick k_s: the plant gets the step from tick k_s on
    t_step = k_s * scenario.dt_control - 0.5 * scenario.dt_physics
    noise = [0.0] * len(outputs)
    noise[j] = sigma
    terms = clean.to_dict()["disturbances"] + [
        {"kind": "step", "channel": channel.name, "time": t_step,
         "value": step if len(step) > 1 else step[0]}]
    others = run_batch([_with(clean, observer=v.observer, noise=noise) for v in runnable]
                       + [_with(clean, observer=v.observer, disturbances=terms)
                          for v in runnable])
    noisy, stepped = others[:len(runnable)], others[len(runnable):]
    t_from = 0.1 * scenario.horizon if t_from is None else float(t_from)
    rows = [_measure(v, b, nz, st, t_from, k_s, sigma)
            for v, b, nz, st in zip(runnable, bases, noisy, stepped)]
    series = {v.label: _series(b, st, rho) for v, b, st in zip(runnable, bases, stepped)
              if b.ok}
    return {"scenario": scenario.name or scenario.plant, "rows": rows, "skipped": skipped,
            "settings": {"sigma": sigma, "noise_on": noise_on,
                         "noise_unit": parts.plant.output_signals.units[j],
                         "step": step, "step_channel": channel.name, "t_step": k_s *
                         scenario.dt_control, "t_from": t_from, "seed": scenario.seed,
                         "channels": list(parts.nominal.disturbance.labels),
                         "units": list(parts.nominal.disturbance.units)},
            "series": series, "definitions": DEFINITIONS}


def _supported(clean, candidates: list[Variant], only) -> tuple[list[Variant], list[dict]]:
    """The variants (those named in ``only``) that build on this plant, and the refused
    ones with the reason."""
    from .validation import check_choice
    if only is not None:
        for label in only:
            check_choice("compare-observers variant", label, [v.label for v in candidates])
        candidates = [v for v in candidates if v.label in only]
    runnable, skipped = [], []
    for v in candidates:
        why = _check(_with(clean, observer=v.observer))
        (skipped.append({"label": v.label, "reason": why}) if why else runnable.append(v))
    if not runnable:
        raise ConfigError("compare-observers: the plant supports none of the observer "
                          "variants: " + "; ".join(f"{s['label']}: {s['reason']}"
                                                   for s in skipped))
    return runnable, skipped


def _same_rows(r, base) -> bool:
    return r.ok and len(r.t) == len(base.t)


def _series(base, stepped, rho: int) -> tuple:
    """(t, w, w_hat, step response of w, of w_hat) for the figure (None: no step run)."""
    w, w_hat = np.asarray(base.w, float), np.asarray(base.w_hat, float)[:, :rho]
    if not _same_rows(stepped, base):
        return np.asarray(base.t, float), w, w_hat, None, None
    return (np.asarray(base.t, float), w, w_hat, np.asarray(stepped.w, float) - w,
            np.asarray(stepped.w_hat, float)[:, :rho] - w_hat)


def _channel_columns(plant, name: str) -> list[int]:
    cols, i = {}, 0
    for ch in plant.channels:
        cols[ch.name] = list(range(i, i + len(ch.signals)))
        i += len(ch.signals)
    return cols[name]


def _measure(v: Variant, base, noisy, stepped, t_from: float, k_s: int, sigma: float) -> dict:
    bad = [f"{what} run {r.failure or r.status}" for what, r in
           (("base", base), ("noisy", noisy), ("step", stepped)) if not r.ok]
    row = {"label": v.label, "observer": v.observer,
           "status": "ok" if not bad else f"failed ({len(bad)} of 3): {bad[0][:70]}"}
    rho = base.w.shape[1]
    meas = []
    t = np.asarray(base.t, float)
    keep = t >= t_from
    dt = float(t[1] - t[0]) if len(t) > 1 else math.nan
    for i in range(rho):
        m = dict.fromkeys(DEFINITIONS, math.nan)
        if base.ok:
            w, wh = np.asarray(base.w, float)[:, i], np.asarray(base.w_hat, float)[:, i]
            m["rms"] = rms((wh - w)[keep])
            m["lag"] = lag(w[keep], wh[keep], dt)
            if _same_rows(noisy, base):
                m["noise_gain"] = noise_gain(np.asarray(noisy.w_hat, float)[keep, i],
                                             wh[keep], sigma)
            if _same_rows(stepped, base):
                dw = np.asarray(stepped.w, float)[:, i] - w
                dwh = np.asarray(stepped.w_hat, float)[:, i] - wh
                i_s = int(np.searchsorted(base.t, k_s * base.spec["dt_control"] - 1e-9))
                m["t63"], m["overshoot"] = step_response(t, dw, dwh, i_s)
        meas.append(m)
    row["channels"] = meas
    return row


# ---- output --------------------------------------------------------------------------------
def _fmt(v, scale=1.0, digits=3) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v * scale:.{digits}g}"


def markdown(result: dict) -> str:
    """One table per disturbance channel, the definitions, the settings and the skipped
    variants."""
    s = result["settings"]
    lines = [f"{result['scenario']}: observer comparison on common random numbers (seed "
             f"{s['seed']}); sensor noise sigma = {s['sigma']:.3g} {s['noise_unit']} on "
             f"{s['noise_on']}; step {', '.join(f'{v:.3g}' for v in s['step'])} on channel "
             f"{s['step_channel']} at t = "
             f"{s['t_step']:g} s; measured over t >= {s['t_from']:g} s", ""]
    for i, (ch, unit) in enumerate(zip(s["channels"], s["units"])):
        lines += [f"channel {ch} [{unit}]", "",
                  f"| observer | poles (1/s) | RMS error [{unit}] | lag [s] | t63 [s] | "
                  f"overshoot [%] | noise gain [{unit}/{s['noise_unit']}] | status |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in result["rows"]:
            m = r["channels"][i]
            poles = ", ".join(f"{p:g}" for p in r["observer"]["poles"])
            lines.append(f"| {r['label']} | {poles} | {_fmt(m['rms'])} | {_fmt(m['lag'])} | "
                         f"{_fmt(m['t63'])} | {_fmt(m['overshoot'], 100)} | "
                         f"{_fmt(m['noise_gain'])} | {r['status']} |")
        lines.append("")
    lines += ["Measures:", ""] + [f"- {k}: {d}" for k, d in result["definitions"].items()]
    if result["skipped"]:
        lines += ["", "Not supported here:", ""] + [
            f"- {s_['label']}: {s_['reason']}" for s_ in result["skipped"]]
    return "\n".join(lines) + "\n"


def write(result: dict, out_dir) -> list[Path]:
    """compare.md, compare.json (rows, skipped, settings) and compare.png."""
    from .validation import strict_json
    from .viz.plots_sampling import comparison_figure
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = out / "compare.md"
    md.write_text(markdown(result))
    js = out / "compare.json"
    js.write_text(json.dumps(strict_json({k: result[k] for k in
                                          ("scenario", "rows", "skipped", "settings",
                                           "definitions")}), indent=2))
    png = comparison_figure(result, out / "compare.png")
    return [md, js, png]
