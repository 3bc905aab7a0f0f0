"""A CasADi Function called on NumPy arrays it keeps, without building a ``DM`` per argument.

``Function.__call__`` with NumPy arguments converts each one to a ``DM`` and each result back:
for the OCP's solve (six vectors in, 108 to 557 values each) that cost 0.3 ms of a 0.9 ms
solve, more than fatrop's own linear algebra. ``Function.buffer`` evaluates on memory the caller
owns instead: the arguments are copied into preallocated arrays the Function reads in place,
and it writes its results into others. Same function, same memory layout, same numbers.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from udmc_sumo.control.solver_cache import LazyFunction


class BufferedCall:
    """``function(*args, **kwargs)`` on owned arrays; results are returned as fresh 1-D
    arrays (a later call overwrites the buffers). An input not given takes the Function's
    default (for an NLP solver: bounds at infinity, guesses and multipliers zero), as in a
    ``Function`` call. Functions with a sparse input or output, or a CasADi without
    ``Function.buffer``, are called the ordinary way, their results converted alike."""

    def __init__(self, function: ca.Function) -> None:
        self.function = function
        f = function
        self.names_in = tuple(f.name_in())
        self.names_out = tuple(f.name_out())
        self._defaults = [float(f.default_in(i)) for i in range(f.n_in())]
        dense = all(f.sparsity_in(i).is_dense() for i in range(f.n_in())) and all(
            f.sparsity_out(i).is_dense() for i in range(f.n_out()))
        self._buffer: Any = None
        if not dense or not hasattr(f, "buffer"):
            return
        self._in = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self._out = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        self._buffer, self._eval = f.buffer()
        for i, arr in enumerate(self._in):
            self._buffer.set_arg(i, memoryview(arr))
        for i, arr in enumerate(self._out):
            self._buffer.set_res(i, memoryview(arr))

    def __call__(self, *args: Any, **kwargs: Any) -> dict[str, np.ndarray]:
        values = dict(zip(self.names_in, args, strict=False)) | kwargs
        if self._buffer is None:
            out = self.function(**values)
            return {name: np.asarray(out[name], dtype=float).ravel(order="F")
                    for name in self.names_out}
        for name, arr, default in zip(self.names_in, self._in, self._defaults, strict=True):
            value = values.get(name)
            if value is None:
                arr.fill(default)
            else:
                # Column-major, as CasADi stores a matrix (a vector either way).
                arr[:] = np.ravel(np.asarray(value, dtype=float), order="F")
        self._eval()
        return {name: arr.copy() for name, arr in zip(self.names_out, self._out, strict=True)}

    def stats(self) -> dict[str, Any]:
        """The last call's statistics (``Function.stats`` of the memory this call uses)."""
        return self._buffer.stats() if self._buffer is not None else self.function.stats()


class BufferedCalls:
    """The buffered call of each Function an owner evaluates, made on its first use. A
    ``solver_cache.LazyFunction`` (the IPOPT retry) is read then. Keyed by the object given,
    which is kept beside its call so that its id cannot be reused meanwhile: a test may swap
    an OCP's solver for another Function."""

    def __init__(self) -> None:
        self._calls: dict[int, tuple[Any, BufferedCall]] = {}

    def __call__(self, function: Any) -> BufferedCall:
        known = self._calls.get(id(function))
        if known is None:
            real = function.function() if isinstance(function, LazyFunction) else function
            known = self._calls[id(function)] = (function, BufferedCall(real))
        return known[1]
