"""Run a block with OpenBLAS on one thread, then restore its thread count.

SLSQP's subproblems and the curve's basis products are tiny matrices: OpenBLAS's worker
threads only add wake-up latency, and on a loaded 2-core machine they made SLSQP 10x
slower (5 to 25 ms per iteration instead of well under 1 ms). One thread also makes the
floating-point results independent of the machine's core count. numpy and scipy each ship
their own OpenBLAS (``numpy.libs``, ``scipy.libs``); both are set. Where neither is found
(another BLAS), the block runs unchanged.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path

__all__ = ["single_blas_thread"]

# (library folder next to the package, get function, set function)
_LIBRARIES = (
    ("numpy", "scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("scipy", "scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
)


@cache
def _controls() -> tuple[tuple[Callable[[], int], Callable[[int], object]], ...]:
    import numpy
    import scipy

    found = []
    for (name, get, set_), package in zip(_LIBRARIES, (numpy, scipy), strict=True):
        folder = Path(package.__file__ or "").parent.parent / f"{name}.libs"
        for lib in sorted(folder.glob("libscipy_openblas*.so")):
            try:
                handle = ctypes.CDLL(str(lib))
                getter, setter = getattr(handle, get), getattr(handle, set_)
            except (OSError, AttributeError):
                continue
            getter.restype = ctypes.c_int
            setter.argtypes = [ctypes.c_int]
            found.append((getter, setter))
    return tuple(found)


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with every OpenBLAS found on one thread; restore the counts after."""
    controls = _controls()
    before = [getter() for getter, _ in controls]
    for _, setter in controls:
        setter(1)
    try:
        yield
    finally:
        for (_, setter), count in zip(controls, before, strict=True):
            setter(count)
