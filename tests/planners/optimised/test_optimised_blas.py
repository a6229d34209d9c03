"""The one-thread OpenBLAS block sets every OpenBLAS it finds to 1 thread and restores it."""

from __future__ import annotations

import pytest

from planners.optimised._blas import _controls, single_blas_thread


def test_single_blas_thread_sets_and_restores() -> None:
    controls = _controls()
    assert len(controls) == 2  # numpy's and scipy's own OpenBLAS in the pinned wheels
    before = [get() for get, _ in controls]
    with single_blas_thread():
        assert [get() for get, _ in controls] == [1, 1]
    assert [get() for get, _ in controls] == before


def test_single_blas_thread_restores_after_an_error() -> None:
    controls = _controls()
    before = [get() for get, _ in controls]
    with pytest.raises(RuntimeError), single_blas_thread():
        raise RuntimeError("inside")
    assert [get() for get, _ in controls] == before
