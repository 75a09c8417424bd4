"""The set-up of the global method's compiled kernels (:mod:`rrr_pin.redundancy._compiled`):
numba's import (with the interrupts deferred), the decorators of the kernels (``_jit``:
cached on disk and recorded with the argument types of the global method's calls, for
:func:`rrr_pin.redundancy._compiled.load`; ``_inner``: the kernels only other kernels
call) and those argument types."""

from __future__ import annotations

from typing import Any, Callable, List, Tuple

from ..signals import interrupts_deferred

__all__: List[str] = []


# numba builds its LLVM objects (context, target machine, execution engine) in Python
# code: numba's import and the first dispatcher below, then each kernel's first call
# (whose blocks are deferred at the call sites). A signal whose handler raises inside one
# of those constructors leaves a half-built object; its __del__ then failed at exit
# ("Exception ignored in ObjectRef.__del__ ... no attribute '_as_parameter_'" after
# `rrr-pin run: terminated (SIGTERM)`, once in a CI run). So they wait for the block.
with interrupts_deferred():
    import numba


def _inner(function):
    """``numba.njit`` for the kernels called only from other kernels: no cache of their
    own (their code is part of each caller's cached library), which saves the cache
    set-up at import (measured: importing this module 0.46 -> 0.32 s)."""
    with interrupts_deferred():  # (the first one builds numba's target context)
        return numba.njit(function)


def _inlined(function):
    """``numba.njit(inline="always")``: a kernel's body inlined into each of its
    callers in numba's own IR, so that a caller passing a constant (a row width) gets
    that body compiled with the constant (its loops unrolled), which LLVM's inliner does
    not do for a large function. Each call compiles a copy: for the few kernels whose
    per-size fast paths measurably pay."""
    with interrupts_deferred():
        return numba.njit(inline="always")(function)


#: The argument types the global method calls the cached kernels with (arrays
#: C-contiguous): :func:`~rrr_pin.redundancy._compiled.load` loads each kernel for them
#: before a run's clock starts.
F1, F2, F3, F4 = (
    numba.float64[::1],
    numba.float64[:, ::1],
    numba.float64[:, :, ::1],
    numba.float64[:, :, :, ::1],
)


I1, B1 = numba.int64[::1], numba.boolean[::1]


i8, f8, b1 = numba.int64, numba.float64, numba.boolean


#: Each cached kernel with the argument types of its calls (``_jit``'s record).
_KERNELS: List[Tuple[Any, Tuple[Any, ...]]] = []


def _jit(*signature: Any) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit`` with the compiled code cached on disk (where no cache directory is
    writable, numba raises then, compiled anew in each process instead), recorded with
    the argument types the global method calls it with for
    :func:`~rrr_pin.redundancy._compiled.load`. Compiled lazily all the same: a call with
    other types (a test's) compiles its own version."""

    def decorate(function: Callable[..., Any]) -> Any:
        with interrupts_deferred():
            try:
                kernel = numba.njit(cache=True)(function)
            except RuntimeError:
                kernel = numba.njit(function)
        _KERNELS.append((kernel, signature))
        return kernel

    return decorate
