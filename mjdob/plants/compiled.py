"""How a plant kind declares its compiled ticks, so that the composed loop
(:mod:`mjdob.kernels.composed`) runs it without a kernel of its own.

A :class:`CompiledPlant` (the ``PlantKind.compiled`` hook) holds two halves that never
meet: :class:`TruthTicks`, plain functions over a true-parameter record and the true
state, and :class:`BeliefTicks`, plain functions over a nominal record only. No function
takes both (the truth/belief boundary, structural in compiled code as in the classes).

Every tick is a plain Python function in the subset numba compiles (loops, arithmetic,
``math``, indexing of float64 arrays), working in place on flat arrays::

    truth  step(tp, x, u, w, h, fail)     one physics step of length h with input u (m,)
                                          and disturbance w (nd,) held: x (n,) in place;
                                          fail[0] = 1.0 on the plant's own failure
           outputs(tp, x, y, z)           the measured output y (p,) and controlled z
           applied(tp, d, w)              the applied disturbance d (nd,) in the nominal
                                          model's channels w (rho,): the recorded ``w``
    belief drift(np, x, u, f)             f(x, u, w = 0) of the nominal model (n,)
           state_from(np, y, w, xh, x)    the nominal state from the measurement
           flat_outputs(np, x, w, Y)      Y[i, j]: the j-th derivative of flat output i
                                          (n_out, r_max), flattened row by row
           flat_input(np, x, v, w, u)     eq. (18)'s input for the flat outputs' v (n_out,)
           ext_drift(np, y, u, g)         optional: g(y, u) of the extended system (22)
                                          (N,), for the ESO (23)

``w`` on the belief side is the estimate (w, w', ..., k rho values, as ``w_hat`` is
recorded), zeros when the controller does not use it. The records are made in Python
from the built objects: ``truth_record(plant) -> (tp, x0)`` (the plant's true
parameters, as its builder got them) and ``belief_record(nominal) -> np`` (the nominal
ones); ``failure_text(tp, x, t)`` words a plant failure as the plant's own step raises it.
``check(plant, nominal)`` returns why a built pair is outside what the ticks implement
(None: inside), e.g. a plant option the step has no code for.

Drift (mjdob/drift.py): ``TruthTicks.fields`` names the true record's leading entries
(``tp[i]`` is the parameter ``fields[i]``, read raw by the ticks at every call); the
composed loop writes a drifting parameter's value p(t_n) there before physics step n, as
the generic loop's ``set_true_params`` does. A drift of a parameter outside ``fields``
takes the generic loop.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable


@dataclass(frozen=True)
class TruthTicks:
    """The plant side: its step, outputs and applied disturbance (module docstring)."""

    step: Callable
    outputs: Callable
    applied: Callable
    #: ``truth_record(plant) -> (tp, x0)``: float arrays from the built plant
    record: Callable[[Any], tuple]
    #: ``failure_text(tp, x, t) -> str``: the plant's own failure, in its words
    failure_text: Callable[..., str]
    #: the true parameters at ``tp[0], tp[1], ...`` by name: what drift may change
    fields: tuple[str, ...] = ()


@dataclass(frozen=True)
class BeliefTicks:
    """The nominal model's side: drift and flatness maps (module docstring)."""

    drift: Callable
    state_from: Callable
    flat_outputs: Callable
    flat_input: Callable
    #: ``belief_record(nominal) -> np``: float array from the nominal model alone
    record: Callable[[Any], Any]
    #: g(y, u) of the extended system (22) for the ESO, or None (no ESO runs)
    ext_drift: Callable | None = None


def no_limits(plant, nominal) -> str | None:
    """The default :attr:`CompiledPlant.check`: every built plant is inside."""
    return None


@dataclass(frozen=True)
class CompiledPlant:
    """A plant kind's ticks for the composed loop.

    ``controllers``: the plant's controller kinds whose built object is a
    :class:`~mjdob.controllers.flatness.FeedbackLinearization` over ``belief`` (its flat
    maps and ``state_from``); any other controller kind of the plant takes the generic
    loop, with its reason said once.
    """

    truth: TruthTicks
    belief: BeliefTicks
    controllers: tuple[str, ...] = ()
    check: Callable[[Any, Any], str | None] = no_limits
