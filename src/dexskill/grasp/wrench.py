"""The contact wrench matrix W of seed 000 eq. 2.

Sign convention (eq. 2): ``W c = -f``. Column j of W is the unit wrench that
contact intensity c_j applies to the object; f is the external wrench acting on
the object besides the contacts (gravity, a task load). Rows are
``[fx, fy, fz, mx, my, mz]``: forces [N] first, then moments [N·m] about the
object's reference point (the origin of the object frame).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from dexskill.grasp.contact import Contact, ContactModel

# Cyclic index shifts for a cross product written out (np.cross is slow on tiny arrays).
_NEXT = [1, 2, 0]
_PREV = [2, 0, 1]


def column_slices(models: Sequence[ContactModel]) -> list[slice]:
    """The columns of W (and entries of c) that belong to each contact.

    Args:
        models: the contact model of each contact, in order.

    Returns:
        One slice per contact.
    """
    slices, start = [], 0
    for model in models:
        slices.append(slice(start, start + model.n_wrenches))
        start += model.n_wrenches
    return slices


def wrench_matrix_batch(
    positions: NDArray[np.float64],
    normals: NDArray[np.float64],
    t1: NDArray[np.float64],
    t2: NDArray[np.float64],
    models: Sequence[ContactModel],
) -> NDArray[np.float64]:
    """W for many instants at once.

    Args:
        positions: contact points [m], object frame, shape (T, m, 3).
        normals: unit inward normals, shape (T, m, 3) or (m, 3).
        t1: first unit tangents, shape (T, m, 3) or (m, 3).
        t2: second unit tangents, shape (T, m, 3) or (m, 3).
        models: the contact model of each of the m contacts.

    Returns:
        W, shape (T, 6, n) with n the total number of unit wrenches.
    """
    positions = np.asarray(positions, dtype=float)
    n_t, m = positions.shape[0], positions.shape[1]
    dirs = np.stack(
        [np.broadcast_to(v, (n_t, m, 3)) for v in (normals, t1, t2)], axis=2
    )  # (T, m, 3 directions, 3)
    p = positions[:, :, None, :]
    moments = p[..., _NEXT] * dirs[..., _PREV] - p[..., _PREV] * dirs[..., _NEXT]
    full = np.zeros((n_t, 6, m, 4))
    full[:, :3, :, :3] = dirs.transpose(0, 3, 1, 2)
    full[:, 3:, :, :3] = moments.transpose(0, 3, 1, 2)
    full[:, 3:, :, 3] = np.broadcast_to(normals, (n_t, m, 3)).transpose(0, 2, 1)
    flat = full.reshape(n_t, 6, m * 4)
    columns = [4 * j + k for j, model in enumerate(models) for k in range(model.n_wrenches)]
    return flat[:, :, columns]


def wrench_matrix(contacts: Sequence[Contact]) -> NDArray[np.float64]:
    """W (6 x n) of a set of contacts, columns in contact order (eq. 2).

    Each contact contributes, in order, its normal force ``[n; p x n]``, its
    tangential forces ``[t1; p x t1]`` and ``[t2; p x t2]`` and, for a soft
    finger, the torsion ``[0; n]``. Friction-less contacts contribute only the
    first column.

    .. math::

        W c = -f

    Args:
        contacts: the contacts, object frame.

    Returns:
        W, shape (6, n); (6, 0) for no contacts.
    """
    if not contacts:
        return np.zeros((6, 0))
    # One instant: fill the columns directly (the batched path costs more than the maths here).
    W = np.zeros((6, sum(c.model.n_wrenches for c in contacts)))
    col = 0
    for c in contacts:
        k = c.model.n_wrenches
        dirs = (c.normal, c.t1, c.t2)[: min(k, 3)]
        p = c.position
        for d in dirs:
            W[:3, col] = d
            W[3, col] = p[1] * d[2] - p[2] * d[1]
            W[4, col] = p[2] * d[0] - p[0] * d[2]
            W[5, col] = p[0] * d[1] - p[1] * d[0]
            col += 1
        if k == 4:
            W[3:, col] = c.normal
            col += 1
    return W
