"""The compiled retargeting solver: :class:`dexskill.hands.retarget.Retargeter`'s inner loop in numba.

Per pose, the same mathematics as the numpy reference (``Retargeter.model``): the
human tips from the glove's chains, the Allegro's tips with their Jacobian and
second derivatives, a damped Newton step (Gauss-Newton where the Hessian is indefinite), joints
held on the bounds they are pushed against. Arrays are in the Allegro's joint order.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@numba.njit(cache=True, nogil=True)
def _first_column(i: int) -> int:
    """The first column the Hessian's arrow fills in row i: a finger's own block; all for the thumb."""
    return 4 * (i // 4) if i < 12 else 0


@numba.njit(cache=True, nogil=True)
def _arrow_solve(
    H: FloatArray,
    S: FloatArray,
    held: NDArray[np.bool_],
    mu: float,
    exact: bool,
    rhs: FloatArray,
    L: FloatArray,
    y: FloatArray,
    x: FloatArray,
) -> bool:
    """x with A x = rhs by Cholesky, and True, for A positive definite; False when it is not.

    A is the step's matrix, read from H (16, 16) without being built: H plus each finger's
    second-order block S (4, 4, 4) where ``exact``, plus ``mu`` on the diagonal; a held
    joint's row and column are the identity's. Index, middle and ring couple only with the
    thumb (the last block), so A is an arrow and L has no fill outside it: each sum runs from
    the first column the arrow fills, which skips only zero products and keeps the dense
    factorisation's order, so the answer is the dense one's to the bit. L, y, x are work
    arrays, (16, 16), (16,), (16,); x holds the answer.
    """
    for i in range(16):
        fi = _first_column(i)
        for k in range(fi, i + 1):
            if held[i] or held[k]:
                acc = 1.0 if i == k else 0.0
            else:
                acc = H[i, k]
                if exact and i // 4 == k // 4:
                    acc += S[i // 4, i % 4, k % 4]
                if i == k:
                    acc += mu
            for m in range(max(fi, _first_column(k)), k):
                acc -= L[i, m] * L[k, m]
            if i == k:
                if acc <= 1e-14:
                    return False
                L[i, i] = np.sqrt(acc)
            else:
                L[i, k] = acc / L[k, k]
    for i in range(16):
        acc = rhs[i]
        for m in range(_first_column(i), i):
            acc -= L[i, m] * y[m]
        y[i] = acc / L[i, i]
    for i in range(15, -1, -1):
        acc = y[i]
        # Below a finger's diagonal: its own block, then the thumb's rows.
        for m in range(i + 1, 4 * (i // 4) + 4 if i < 12 else 16):
            acc -= L[m, i] * x[m]
        if i < 12:
            for m in range(12, 16):
                acc -= L[m, i] * x[m]
        x[i] = acc / L[i, i]
    return True


@numba.njit(cache=True, nogil=True)
def human_targets(
    pose: FloatArray,
    lengths: FloatArray,
    chain_of: NDArray[np.int64],
    base_pos: FloatArray,
    base_rot: FloatArray,
    scale: float,
    tip_offset: FloatArray,
) -> FloatArray:
    """The scaled human vectors of one pose.

    Args:
        pose: the 10 human angles [rad], shape (10,).
        lengths: the chains' phalanx lengths [m], shape (3 chains, 3).
        chain_of: the chain each finger follows, shape (4,).
        base_pos: the fingers' base positions in the palm frame [m], shape (4, 3).
        base_rot: the fingers' base rotations, shape (4, 3, 3).
        scale: s [-].
        tip_offset: o, added to each scaled tip [m], shape (4, 3) (the pinches follow the tips).

    Returns:
        s·v_human [m], shape (7, 3): the 4 tips s·h + o, then index, middle, ring minus thumb.
    """
    tips = np.empty((4, 3))
    for f in range(4):
        k = chain_of[f]
        phi = 0.0
        palmar = 0.0
        along = 0.0
        for j in range(3):
            phi += pose[3 * k + j]
            palmar += lengths[k, j] * np.sin(phi)
            along += lengths[k, j] * np.cos(phi)
        spread = pose[9] if f == 0 else 0.0
        local = (palmar, -np.sin(spread) * along, np.cos(spread) * along)
        for c in range(3):
            tips[f, c] = base_pos[f, c] + (
                base_rot[f, c, 0] * local[0] + base_rot[f, c, 1] * local[1] + base_rot[f, c, 2] * local[2]
            )
    out = np.empty((7, 3))
    for f in range(4):
        out[f] = scale * tips[f] + tip_offset[f]
    for f in range(3):
        out[4 + f] = scale * (tips[f] - tips[3]) + (tip_offset[f] - tip_offset[3])
    return out


@numba.njit(cache=True, nogil=True)
def _model(
    q: FloatArray,
    targets: FloatArray,
    q_pref: FloatArray,
    weights: FloatArray,
    geometry: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    g: FloatArray,
    H: FloatArray,
    S: FloatArray,
) -> float:
    """Cost at one q; writes the gradient into ``g`` (16,), the Gauss-Newton Hessian into ``H`` (16, 16)
    and each finger's second-order block into ``S`` (4 fingers, 4, 4): the exact Hessian is H + S.

    Written with scalars into preallocated arrays: it runs ~10 times per pose, and small
    allocations would cost more than its arithmetic.
    """
    base_pos, base_rot, offsets, axes_local, tip_local = geometry
    wt2, wp2, wq2 = weights[0] ** 2, weights[1] ** 2, weights[2] ** 2
    tips = np.empty((4, 3))
    anchors = np.empty((4, 4, 3))
    axes = np.empty((4, 4, 3))
    R = np.empty((3, 3))
    Rn = np.empty((3, 3))
    for f in range(4):
        R[:, :] = base_rot[f]
        for c in range(3):
            anchors[f, 0, c] = base_pos[f, c]
        for j in range(4):
            if j > 0:
                for c in range(3):
                    anchors[f, j, c] = anchors[f, j - 1, c] + (
                        R[c, 0] * offsets[f, j, 0] + R[c, 1] * offsets[f, j, 1] + R[c, 2] * offsets[f, j, 2]
                    )
            x, y, z = axes_local[f, j, 0], axes_local[f, j, 1], axes_local[f, j, 2]
            for c in range(3):
                axes[f, j, c] = R[c, 0] * x + R[c, 1] * y + R[c, 2] * z
            # R ← R · Rot(axis, q): Rodrigues' matrix, multiplied in place.
            cq, sq = np.cos(q[4 * f + j]), np.sin(q[4 * f + j])
            C = 1.0 - cq
            m00, m01, m02 = cq + x * x * C, x * y * C - z * sq, x * z * C + y * sq
            m10, m11, m12 = y * x * C + z * sq, cq + y * y * C, y * z * C - x * sq
            m20, m21, m22 = z * x * C - y * sq, z * y * C + x * sq, cq + z * z * C
            for c in range(3):
                r0, r1, r2 = R[c, 0], R[c, 1], R[c, 2]
                Rn[c, 0] = r0 * m00 + r1 * m10 + r2 * m20
                Rn[c, 1] = r0 * m01 + r1 * m11 + r2 * m21
                Rn[c, 2] = r0 * m02 + r1 * m12 + r2 * m22
            R[:, :] = Rn
        for c in range(3):
            tips[f, c] = anchors[f, 3, c] + (
                R[c, 0] * tip_local[f, 0] + R[c, 1] * tip_local[f, 1] + R[c, 2] * tip_local[f, 2]
            )
    B = np.empty((4, 4, 3))  # J's columns: a_j × (p_tip − p_j)
    for f in range(4):
        for j in range(4):
            dx = tips[f, 0] - anchors[f, j, 0]
            dy = tips[f, 1] - anchors[f, j, 1]
            dz = tips[f, 2] - anchors[f, j, 2]
            ax, ay, az = axes[f, j, 0], axes[f, j, 1], axes[f, j, 2]
            B[f, j, 0] = ay * dz - az * dy
            B[f, j, 1] = az * dx - ax * dz
            B[f, j, 2] = ax * dy - ay * dx
    # Each vector's miss r costs w²·ρ(‖r‖), the Huber loss of width δ: ρ(d) = d²/2 up to δ,
    # δ(d − δ/2) beyond; δ = 0 is least squares. omega = ρ'(d)/d weighs the miss in the gradient.
    delta = weights[3]
    e = np.empty((4, 3))  # what each tip carries into the gradient; the thumb's opposes the pinches
    miss = np.empty((7, 3))
    omega = np.ones(7)
    cost = 0.0
    for v in range(7):
        d2 = 0.0
        for c in range(3):
            r = tips[v, c] - targets[v, c] if v < 4 else tips[v - 4, c] - tips[3, c] - targets[v, c]
            miss[v, c] = r
            d2 += r * r
        w2 = wt2 if v < 4 else wp2
        d = np.sqrt(d2)
        if delta > 0.0 and d > delta:
            omega[v] = delta / d
            cost += w2 * delta * (d - 0.5 * delta)
        else:
            for c in range(3):
                cost += 0.5 * w2 * miss[v, c] * miss[v, c]
    for f in range(4):
        for c in range(3):
            e[f, c] = wt2 * omega[f] * miss[f, c]
    for f in range(3):
        for c in range(3):
            r = wp2 * omega[4 + f] * miss[4 + f, c]
            e[f, c] += r
            e[3, c] -= r
    for i in range(16):
        d = q[i] - q_pref[i]
        cost += 0.5 * wq2 * d * d
        f, j = i // 4, i % 4
        g[i] = B[f, j, 0] * e[f, 0] + B[f, j, 1] * e[f, 1] + B[f, j, 2] * e[f, 2] + wq2 * d
    H[:, :] = 0.0
    for f in range(4):
        for h in range(f, 4):
            if f == h and f == 3:
                coef = wt2 * omega[3] + wp2 * (omega[4] + omega[5] + omega[6])
            elif f == h:
                coef = wt2 * omega[f] + wp2 * omega[4 + f]
            elif h == 3:
                coef = -wp2 * omega[4 + f]
            else:
                continue
            for j in range(4):
                for k in range(4):
                    v = coef * (B[f, j, 0] * B[h, k, 0] + B[f, j, 1] * B[h, k, 1] + B[f, j, 2] * B[h, k, 2])
                    H[4 * f + j, 4 * h + k] = v
                    H[4 * h + k, 4 * f + j] = v
    # Beyond δ, ∇²ρ(r) = ω (I − r̂ r̂ᵀ): no curvature along the miss itself, w²ω (Jᵀr̂)(Jᵀr̂)ᵀ less.
    u = np.empty(16)
    for v in range(7):
        if omega[v] >= 1.0:
            continue
        drop = (wt2 if v < 4 else wp2) * omega[v]
        d = np.sqrt(miss[v, 0] ** 2 + miss[v, 1] ** 2 + miss[v, 2] ** 2)
        f = v if v < 4 else v - 4
        u[:] = 0.0
        for j in range(4):
            u[4 * f + j] = (B[f, j, 0] * miss[v, 0] + B[f, j, 1] * miss[v, 1] + B[f, j, 2] * miss[v, 2]) / d
            if v >= 4:
                u[12 + j] = -(B[3, j, 0] * miss[v, 0] + B[3, j, 1] * miss[v, 1] + B[3, j, 2] * miss[v, 2]) / d
        for a in range(16):
            if u[a] != 0.0:
                for b in range(16):
                    H[a, b] -= drop * u[a] * u[b]
    # e · ∂²p/∂q_j∂q_k = e · a_j × (a_k × (p − p_k)) for j ≤ k, finger by finger.
    for f in range(4):
        ex, ey, ez = e[f, 0], e[f, 1], e[f, 2]
        for j in range(4):
            ax, ay, az = axes[f, j, 0], axes[f, j, 1], axes[f, j, 2]
            for k in range(j, 4):
                bx, by, bz = B[f, k, 0], B[f, k, 1], B[f, k, 2]
                v = ex * (ay * bz - az * by) + ey * (az * bx - ax * bz) + ez * (ax * by - ay * bx)
                S[f, j, k] = v
                S[f, k, j] = v
    for i in range(16):
        H[i, i] += wq2
    return cost


@numba.njit(cache=True, nogil=True)
def solve_one(
    q: FloatArray,
    targets: FloatArray,
    q_pref: FloatArray,
    weights: FloatArray,
    geometry: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    lower: FloatArray,
    upper: FloatArray,
    max_iterations: int,
    tolerance_rad: float,
) -> tuple[int, bool]:
    """Damped Newton for one pose from ``q``, which it overwrites with the answer.

    Args:
        q: the start [rad], shape (16,); the answer on return.
        targets: s·v_human [m], shape (7, 3).
        q_pref: the posture term's target [rad], shape (16,).
        weights: w_t, w_p, w_q and the Huber width δ [m] (0: least squares), shape (4,).
        geometry: the Allegro's base positions, base rotations, joint offsets, axes, tip centres.
        lower: lower joint limits [rad], shape (16,).
        upper: upper joint limits [rad], shape (16,).
        max_iterations: iterations at most.
        tolerance_rad: converged when an accepted step moves no joint further [rad].

    Returns:
        The iterations taken and whether it converged.
    """
    for i in range(16):
        q[i] = min(max(q[i], lower[i]), upper[i])
    mu = 1e-6
    g, H, S = np.empty(16), np.empty((16, 16)), np.empty((4, 4, 4))
    g_new, H_new, S_new = np.empty(16), np.empty((16, 16)), np.empty((4, 4, 4))
    cost = _model(q, targets, q_pref, weights, geometry, g, H, S)
    held = np.zeros(16, dtype=np.bool_)
    fixed = np.zeros(16)
    step = np.zeros(16)
    rhs, x, y, L = np.empty(16), np.empty(16), np.empty(16), np.empty((16, 16))
    q_new = np.empty(16)
    for it in range(1, max_iterations + 1):
        for i in range(16):
            # A joint on a bound whose descent direction points out of the box is held there.
            held[i] = (q[i] <= lower[i] and g[i] > 0.0) or (q[i] >= upper[i] and g[i] < 0.0)
            fixed[i] = 0.0
        for _ in range(3):
            for i in range(16):
                acc = g[i]
                for k in range(16):
                    if fixed[k] != 0.0:
                        acc += H[i, k] * fixed[k]
                rhs[i] = 0.0 if held[i] else acc + mu * fixed[i]
            # Newton where the exact Hessian is positive definite, Gauss-Newton where it is not.
            solved = _arrow_solve(H, S, held, mu, True, rhs, L, y, x)
            if not solved and not _arrow_solve(H, S, held, mu, False, rhs, L, y, x):
                x[:] = rhs  # neither factorises: a gradient step, which the damping then scales
            for i in range(16):
                step[i] = fixed[i] - x[i]
            crossing = False
            # A joint the step would carry past a bound is put on it, and the others re-solved.
            for i in range(16):
                if not held[i] and (q[i] + step[i] < lower[i] or q[i] + step[i] > upper[i]):
                    held[i] = True
                    fixed[i] = min(max(q[i] + step[i], lower[i]), upper[i]) - q[i]
                    crossing = True
            if not crossing:
                break
        moved = 0.0
        for i in range(16):
            q_new[i] = min(max(q[i] + step[i], lower[i]), upper[i])
            moved = max(moved, abs(q_new[i] - q[i]))
        cost_new = _model(q_new, targets, q_pref, weights, geometry, g_new, H_new, S_new)
        if cost_new <= cost:
            # Converged: no joint moves by more than the tolerance, or the cost no longer falls.
            flat = cost - cost_new <= 1e-10 * cost + 1e-20
            q[:] = q_new
            cost = cost_new
            g, g_new = g_new, g
            H, H_new = H_new, H
            S, S_new = S_new, S
            mu = max(mu / 4.0, 1e-9)
            if moved <= tolerance_rad or flat:
                return it, True
        elif cost_new - cost <= 1e-12 * cost + 1e-20:
            return it, True  # the step's change is rounding: q is as good as it gets
        else:
            mu = max(mu * 8.0, 1e-4)
            if mu > 1e3:
                return it, False
    return max_iterations, False


@numba.njit(cache=True, nogil=True, parallel=True)
def solve_batch(
    q: FloatArray,
    targets: FloatArray,
    q_pref: FloatArray,
    weights: FloatArray,
    geometry: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    lower: FloatArray,
    upper: FloatArray,
    max_iterations: int,
    tolerance_rad: float,
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """:func:`solve_one` on each row of ``q``, in place, the poses spread over the cores.

    Args:
        q: the starts [rad], shape (N, 16); the answers on return.
        targets: s·v_human [m], shape (N, 7, 3).
        q_pref: the posture terms' targets [rad], shape (N, 16).
        weights: w_t, w_p, w_q and the Huber width δ [m] (0: least squares), shape (4,).
        geometry: as for :func:`solve_one`.
        lower: lower joint limits [rad], shape (16,).
        upper: upper joint limits [rad], shape (16,).
        max_iterations: iterations per pose at most.
        tolerance_rad: the step tolerance [rad].

    Returns:
        Iterations (N,) and converged (N,) per pose.
    """
    n = q.shape[0]
    iterations = np.zeros(n, dtype=np.int64)
    converged = np.zeros(n, dtype=np.bool_)
    for i in numba.prange(n):
        it, ok = solve_one(
            q[i], targets[i], q_pref[i], weights, geometry, lower, upper, max_iterations, tolerance_rad
        )
        iterations[i] = it
        converged[i] = ok
    return iterations, converged


@numba.njit(cache=True, nogil=True, parallel=True)
def solve_streams(
    q_start: FloatArray,
    stream_starts: NDArray[np.int64],
    targets: FloatArray,
    q_pref: FloatArray,
    weights: FloatArray,
    geometry: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    lower: FloatArray,
    upper: FloatArray,
    max_iterations: int,
    tolerance_rad: float,
) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.bool_]]:
    """:func:`solve_one` frame by frame along each stream, each frame from the last one's answer.

    The streams are spread over the cores and each is solved in order, so the answers do not
    depend on the number of threads.

    Args:
        q_start: each stream's first start [rad], shape (S, 16).
        stream_starts: the first row of each stream, then N, shape (S + 1,), increasing.
        targets: s·v_human [m], shape (N, 7, 3), the streams' frames one after another.
        q_pref: the posture terms' targets [rad], shape (N, 16).
        weights: w_t, w_p, w_q and the Huber width δ [m] (0: least squares), shape (4,).
        geometry: as for :func:`solve_one`.
        lower: lower joint limits [rad], shape (16,).
        upper: upper joint limits [rad], shape (16,).
        max_iterations: iterations per frame at most.
        tolerance_rad: the step tolerance [rad].

    Returns:
        The answers [rad] (N, 16), iterations (N,) and converged (N,) per frame.
    """
    n = targets.shape[0]
    q_out = np.empty((n, 16))
    iterations = np.zeros(n, dtype=np.int64)
    converged = np.zeros(n, dtype=np.bool_)
    for s in numba.prange(stream_starts.shape[0] - 1):
        q = q_start[s].copy()
        for i in range(stream_starts[s], stream_starts[s + 1]):
            it, ok = solve_one(
                q, targets[i], q_pref[i], weights, geometry, lower, upper, max_iterations, tolerance_rad
            )
            q_out[i] = q
            iterations[i] = it
            converged[i] = ok
    return q_out, iterations, converged


@numba.njit(cache=True, nogil=True)
def model_one(
    q: FloatArray,
    targets: FloatArray,
    q_pref: FloatArray,
    weights: FloatArray,
    geometry: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
) -> tuple[float, FloatArray, FloatArray]:
    """The compiled cost, gradient and exact Hessian of one pose, for checking against the numpy reference.

    Args:
        q: joints [rad], shape (16,).
        targets: s·v_human [m], shape (7, 3).
        q_pref: the posture term's target [rad], shape (16,).
        weights: w_t, w_p, w_q and the Huber width δ [m] (0: least squares), shape (4,).
        geometry: as for :func:`solve_one`.

    Returns:
        C [m²], ∇C (16,), ∇²C (16, 16).
    """
    g, H, S = np.empty(16), np.empty((16, 16)), np.empty((4, 4, 4))
    cost = _model(q, targets, q_pref, weights, geometry, g, H, S)
    for f in range(4):
        H[4 * f : 4 * f + 4, 4 * f : 4 * f + 4] += S[f]
    return cost, g, H
