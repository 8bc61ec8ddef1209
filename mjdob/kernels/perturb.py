"""The sensor and actuator ticks for compiled loops: :mod:`mjdob.sensors` and
:mod:`mjdob.actuators`' own tick functions, jitted (not copies), and the members' records
stacked for a group.

A group's members share whether a sensor or an actuator is on (``batch.group_key``); their
delay rings may differ in length, so each is padded to the group's longest: a ring longer
than the delay it serves reads the same samples (``n % size`` over more history).
"""
from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from .. import actuators, drift, sensors
from .jitcache import jit

sensor_delay_bias = jit(sensors.sensor_delay_bias)
sensor_sample = jit(sensors.sensor_sample)
sensor_store = jit(sensors.sensor_store)
sensor_wants = jit(sensors.sensor_wants)
actuator_command = jit(actuators.actuator_command)
# drift_values calls drift_relative, a plain function too: registered so that the jitted
# caller compiles it (a plain function is otherwise an untyped global to numba)
register_jitable(drift.drift_relative)
drift_values = jit(drift.drift_values)


def _stack(rows: list[np.ndarray], pad_rows: bool = False) -> np.ndarray:
    """Members' arrays stacked; with ``pad_rows`` each padded with zero rows to the
    longest (the delay rings)."""
    if pad_rows:
        n = max(r.shape[0] for r in rows)
        rows = [np.concatenate([r, np.zeros((n - r.shape[0], *r.shape[1:]), r.dtype)])
                for r in rows]
    return np.ascontiguousarray(np.stack(rows))


def stacked_sensors(parts_list, p: int, substeps: int) -> tuple[bool, sensors.SensorArrays]:
    """(any sensor, the members' SensorArrays stacked); ideal sensors: inert rows."""
    have = [pt.sensor is not None for pt in parts_list]
    if not any(have):
        B = len(parts_list)
        z, zb = np.zeros((B, p)), np.zeros((B, 4), dtype=bool)
        return False, sensors.SensorArrays(z, z, z, z, z, np.zeros((B, p), np.int64),
                                           np.zeros((B, 0, p)), np.zeros((B, substeps), bool),
                                           z.copy(), zb)
    arrays = [pt.sensor.arrays for pt in parts_list]
    return True, sensors.SensorArrays(*[
        _stack([getattr(a, f).copy() for a in arrays], pad_rows=(f == "buf"))
        for f in sensors.SensorArrays._fields])


def sensor_draws(parts_list, count: int, p: int) -> np.ndarray:
    """Each member's uniforms of ``count`` ticks (count, 3, p), from its sensor's stream:
    one draw of (count, 3, p) is the same stream as ``count`` draws of (3, p)."""
    out = np.zeros((len(parts_list), count, 3, p))
    for b, pt in enumerate(parts_list):
        if pt.sensor is not None and pt.sensor.random:
            out[b] = pt.sensor.rng.random((count, 3, p))
    return out


def stacked_actuators(parts_list, m: int, substeps: int) -> tuple[bool,
                                                                   actuators.ActuatorArrays]:
    """(any actuator, the members' ActuatorArrays stacked); ideal actuators: inert rows."""
    have = [pt.actuator is not None for pt in parts_list]
    B = len(parts_list)
    if not any(have):
        z = np.zeros((B, m))
        return False, actuators.ActuatorArrays(
            z, z, z, np.zeros((B, substeps, m), np.int64), np.zeros((B, 1, m)), z.copy(),
            np.zeros((B, substeps, m)), np.zeros((B, m), bool), np.zeros((B, 1), bool))
    arrays = [pt.actuator.arrays for pt in parts_list]
    return True, actuators.ActuatorArrays(*[
        _stack([getattr(a, f).copy() for a in arrays], pad_rows=(f == "hist"))
        for f in actuators.ActuatorArrays._fields])


def stacked_drift(parts_list, fields: tuple[str, ...]):
    """(any drift, the members' DriftArrays stacked, target): ``target[b, i]`` is the
    index in ``fields`` (the kernel's parameter vector) of member b's i-th drifting
    parameter, -1 for padding; members without drift get inert rows (no term, amount 0
    pads: adding 0.0 leaves a sum's bits as they are)."""
    schedules = [pt.live.schedule if pt.live is not None else None for pt in parts_list]
    B = len(parts_list)
    n_terms = max([len(s.arrays.param) for s in schedules if s is not None] + [1])
    n_par = max([len(s.names) for s in schedules if s is not None] + [1])
    ints = np.zeros((B, n_terms), np.int64)
    floats = [np.zeros((B, n_terms)) for _ in range(4)]
    floats[3][:] = 1.0   # a padding term's period (never a step, ramp or sine of amount 0)
    base, target = np.zeros((B, n_par)), np.full((B, n_par), -1, np.int64)
    shape = np.zeros((B, n_terms), np.int64)
    for b, s in enumerate(schedules):
        if s is None:
            continue
        a, n = s.arrays, len(s.arrays.param)
        ints[b, :n], shape[b, :n] = a.param, a.shape
        for f, col in zip(floats, (a.start, a.amount, a.duration, a.period)):
            f[b, :n] = col
        base[b, :len(s.names)] = a.base
        target[b, :len(s.names)] = [fields.index(name) for name in s.names]
    return (any(s is not None for s in schedules),
            drift.DriftArrays(ints, shape, *floats, base), target)


def drifting(parts) -> set[str]:
    """The true parameters a run's drift schedule changes (empty without one)."""
    live = getattr(parts, "live", None)
    schedule = live.schedule if live is not None else None
    return set(schedule.names) if schedule is not None else set()


def live_unsupported(live, in_kernel: tuple[str, ...], why: str,
                     state_terms: bool = False) -> str | None:
    """Why a kernel cannot run this run's live truth (None: it can): a state-dependent
    disturbance (unless ``state_terms``: the kernel adds them), or drift of a parameter
    outside ``in_kernel`` (``why``: where those live, e.g. the MuJoCo model)."""
    if live is None:
        return None
    if live.dist.state_dependent and not state_terms:
        return "a state-dependent disturbance"
    if live.schedule is None:
        return None
    outside = [n for n in live.schedule.names if n not in in_kernel]
    return f"drift of {', '.join(outside)} ({why})" if outside else None
