"""Numerical tables for the compiled kernels as numpy records.

The kernels read their parameters and scratch space through attribute access
(``A.W``, ``W.M``). A tuple of arrays would do the same, but numba reference-counts every
array of a tuple each time the tuple is passed to another compiled function, with an
atomic operation per array: in the simulation loop that cost more than a third of the
run time. A numpy record (one block of memory, passed by pointer) carries the same
fields with no reference counting.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

__all__ = ["as_record"]


def as_record(values: NamedTuple, *, readonly: bool) -> np.record:
    """A numpy record with the fields, shapes and dtypes of a NamedTuple instance.

    Arrays keep their shape and dtype, Python floats become float64, ints int64, bools
    bool. With ``readonly`` the record (and every array read from it) cannot be written.
    """
    fields: list[tuple[Any, ...]] = []
    for name, value in zip(values._fields, values):
        if isinstance(value, np.ndarray):
            fields.append((name, value.dtype, value.shape))
        elif isinstance(value, (bool, np.bool_)):
            fields.append((name, np.bool_))
        elif isinstance(value, (int, np.integer)):
            fields.append((name, np.int64))
        else:
            fields.append((name, np.float64))
    arr = np.zeros(1, dtype=np.dtype(fields)).view(np.recarray)  # a view: np.rec.array would copy
    for name, value in zip(values._fields, values):
        arr[0][name] = value
    if readonly:
        arr.setflags(write=False)
    return arr[0]
