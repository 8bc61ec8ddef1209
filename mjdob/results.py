"""Result of one run: labelled arrays, the scenario spec, status and metrics; save and load.

Arrays (one row per controller tick, ``T`` rows):

==============  ==================================================================
``t``           time, s (T,)
``x``           true state, nominal model's order and units (T, n)
``y``           measurements as the observer and controller saw them (T, p); when they are
                the true state itself (full state measured, no noise) ``y`` is ``x``
                and is stored once
``u``           input applied over the following period, after actuator limits (T, m)
``saturated``   1 where an input was at an actuator limit (T, m), uint8
``d``           injected disturbance in its channels' units (T, nd)
``d_dot``       analytic time derivative of ``d`` (deterministic terms only) (T, nd)
``w``           true disturbance in the nominal model's units (T, rho)
``w_hat``       estimates w, w', ... (T, rho*k); zero columns when no observer runs
``x_hat``       observer's state estimate where it gives one (T, n_hat)
``z``           true controlled outputs (T, q)
``y_ref``       their reference (T, q)
``event``       1 at ticks where an event-based controller replanned (T,), uint8
``event_times`` times of those events, s (E,)
``extra``       plant-specific per-tick values, see ``signals['extra']`` (T, ne)
==============  ==================================================================

A run may keep only every k-th tick (``record_period`` in the spec, and always the last):
rows are then the kept ticks, and the metrics weigh each row by the time to the next.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .plants.base import Signals

ARRAYS = ("t", "x", "y", "u", "saturated", "d", "d_dot", "w", "w_hat", "x_hat", "z", "y_ref",
          "event", "extra")


@dataclass
class Result:
    arrays: dict[str, np.ndarray]
    signals: dict[str, Signals]
    spec: dict[str, Any]
    status: str = "ok"             # "ok" or "failed"
    failure: str = ""              # what went wrong, for failed runs
    metrics: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    #: arrays that are another array itself (``{"y": "x"}``): stored once
    aliases: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        for name, target in self.aliases.items():
            self.arrays[name] = self.arrays[target]

    def alias(self, name: str, target: str) -> None:
        """Make array ``name`` the array ``target`` (same object; saved once)."""
        self.aliases[name] = target
        self.arrays[name] = self.arrays[target]

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        if name == "event_times":
            return arrays["t"][arrays["event"] > 0]
        raise AttributeError(name)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def name(self) -> str:
        return self.spec.get("name", "")

    def column(self, array: str, label: str) -> np.ndarray:
        """One column by its label, e.g. ``result.column("x", "x1")``."""
        labels = self.signals[array].labels
        if label not in labels:
            raise KeyError(f"{array}: no column {label!r}; columns: {', '.join(labels)}")
        return self.arrays[array][:, labels.index(label)]

    # ---- files -------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        return {
            "name": self.name, "status": self.status, "failure": self.failure,
            "spec": self.spec,
            "columns": {k: {"labels": list(s.labels), "units": list(s.units)}
                        for k, s in self.signals.items()},
            "metrics": self.metrics, "versions": self.versions,
            "n_ticks": int(self.arrays["t"].shape[0]), "aliases": self.aliases,
        }

    def save(self, out_dir: str | Path) -> Path:
        """Write ``result.npz`` and ``summary.json`` into ``out_dir``, each atomically."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        arrays = {k: v for k, v in self.arrays.items() if k not in self.aliases}
        arrays["event_times"] = self.event_times
        with _atomic(out / "result.npz") as tmp:
            np.savez_compressed(tmp, **arrays)
        text = json.dumps(self.summary(), indent=2, default=_json_default)
        atomic_write_bytes(out / "summary.json", text.encode())
        return out

    @classmethod
    def load(cls, out_dir: str | Path) -> "Result":
        out = Path(out_dir)
        summary = json.loads((out / "summary.json").read_text())
        with np.load(out / "result.npz") as data:
            arrays = {k: data[k] for k in data.files if k != "event_times"}
        signals = {k: Signals(tuple(v["labels"]), tuple(v["units"]))
                   for k, v in summary["columns"].items()}
        return cls(arrays=arrays, signals=signals, spec=summary["spec"],
                   status=summary["status"], failure=summary["failure"],
                   metrics=summary["metrics"], versions=summary["versions"],
                   aliases=summary.get("aliases", {}))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


class _atomic:
    """Context manager giving a temporary path that replaces ``path`` only on success."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self) -> Any:
        fd, name = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.",
                                    suffix=".tmp")
        self.fh = os.fdopen(fd, "wb")
        self.tmp = name
        return self.fh

    def __exit__(self, exc_type, exc, tb) -> None:
        self.fh.close()
        if exc_type is None:
            os.chmod(self.tmp, 0o666 & ~_umask())  # mkstemp makes it private; use the umask
            os.replace(self.tmp, self.path)
        else:
            os.unlink(self.tmp)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with _atomic(path) as fh:
        fh.write(data)


def versions() -> dict[str, str]:
    import mujoco
    import scipy

    from . import __version__
    return {"mjdob": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "mujoco": mujoco.__version__}
