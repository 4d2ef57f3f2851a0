"""How the sim package compiles its kernels: :func:`compiled`, numba with a disk cache.

Every kernel module decorates its functions with :func:`compiled`, so that they
share one set of numba options. A kernel that calls a kernel of another module
imports it by name (``from dexskill.sim.ray_kernels import cast_pad``), which is
what numba needs to compile the call and to cache the caller.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

_F = TypeVar("_F", bound=Callable[..., Any])


def compiled(function: _F) -> _F:
    """Compile ``function`` with numba, cached on disk, with numpy's division semantics.

    Divisions by zero give ±inf or NaN as in numpy (``error_model="numpy"``); the ray
    casts rely on that.

    Args:
        function: the Python function to compile, in numba's nopython subset.

    Returns:
        The compiled dispatcher, called like ``function``.
    """
    return cast(_F, numba.njit(cache=True, nogil=True, error_model="numpy")(function))
