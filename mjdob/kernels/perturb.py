"""The sensor and actuator ticks for compiled loops: :mod:`mjdob.sensors` and
:mod:`mjdob.actuators`' own tick functions, jitted (not copies), and the members' records
stacked for a group.

A group's members share whether a sensor or an actuator is on (``batch.group_key``); their
delay rings may differ in length, so each is padded to the group's longest: a ring longer
than the delay it serves reads the same samples (``n % size`` over more history).
"""
from __future__ import annotations

import numpy as np

from .. import actuators, sensors
from .jitcache import jit

sensor_delay_bias = jit(sensors.sensor_delay_bias)
sensor_sample = jit(sensors.sensor_sample)
sensor_store = jit(sensors.sensor_store)
sensor_wants = jit(sensors.sensor_wants)
actuator_command = jit(actuators.actuator_command)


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
