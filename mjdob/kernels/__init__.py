"""Compiled closed loops (numba): the same sampled-data loop as :func:`mjdob.sim.run`, for
the built-in components, on a batch of members at once.

A kernel module (``hvac``, ``ucat``, ``amb``) implements one plant kind's whole loop —
plant physics (MuJoCo called from compiled code for the MuJoCo plants), observer,
controller, reference, actuator limits and validity checks — for the component types it
knows. :mod:`mjdob.kernels.driver` runs a group of members chunk by chunk: it evaluates the
disturbances and sensor noise for the chunk in numpy (the same seeded streams as the
generic loop), calls the kernel, and turns the recorded rows into :class:`~mjdob.Result`.

The generic loop in :mod:`mjdob.sim` stays the reference: every kernel is tested against
it (states within 1e-9 relative, same status and events). ``MJDOB_KERNELS=0`` in the
environment selects the generic loop everywhere; so does numba missing or unable to
compile, with one line on stderr (:mod:`mjdob.kernels.jitcache`, which also chooses where
the compiled code is cached). ``Result.engine`` records which loop ran.

numba is imported only when a kernel is first used, so ``import mjdob`` stays light.
"""
