"""Compiled (numba) kernels of the hybrid ANFIS epoch on a grid rule base.

Used by :class:`gearnet.models.anfis.hybrid_fast.NumbaGridEpoch`; importing this module fails with
``ImportError`` when numba is not installed, and the trainer then runs grid rule bases on the
general NumPy workspace (:class:`gearnet.models.anfis.hybrid_fast.FastEpoch`).

Layout: everything is batch-last (``[..., B]``, C-contiguous), so each inner loop runs over the
samples and vectorises.  All arithmetic is float64.  The kernels are single-threaded (no
``parallel=True``), so their results do not depend on the thread count.  The reductions over
the samples (training error, premise gradient) are compiled with ``reassoc`` (and ``contract``,
i.e. FMA) so that LLVM can vectorise them; this changes only the order of the float64 additions
(a fixed order for a given machine, hence bit-reproducible from run to run).  No other
fast-math flag is used: NaN/inf semantics, division and ``exp`` are IEEE.

``exp`` itself is left to NumPy between two kernels: numba calls the scalar libm ``exp``, which
is about 5x slower here than NumPy's SIMD loop.

The row program (:func:`grid_forward`) computes rows of a small block scratch ``S`` (128
samples, so it stays in L1/L2) as products of earlier rows: the normalised firing strengths
``W[r] = prod_k mubar[k, j(r, k)]`` and the two Kronecker factors ``QL``, ``QR`` of the Gram
matrix (see :class:`~gearnet.models.anfis.hybrid_fast.NumbaGridEpoch`), whose product is accumulated
block by block by BLAS ``dgemm``.  BLAS and LAPACK are called from inside the kernels through function
pointers (:func:`_find_dgemm`, :func:`_find_dposv`): MKL's ``dgemm`` as exported by torch's
``libtorch_cpu`` (SciPy's BLAS where it is not), SciPy's LAPACK ``dposv``.  The pointers are
arguments of the kernels, not compiled-in constants, so numba's on-disk cache stays valid.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "premise_update_adam", "premise_update_normalised", "membership_args", "grid_forward", "assemble_gram",
    "outputs_and_gradient", "solve_and_outputs",
]

_REDUCE = {"reassoc", "contract"}


def _find_dgemm(prefer_mkl: bool = True):
    """A Fortran ``dgemm`` callable from the kernels: ``(function pointer, BLAS integer dtype,
    MKL_Set_Num_Threads_Local or None)``.  MKL's ``dgemm_64_`` (64-bit integers) exported by
    torch's ``libtorch_cpu`` where present (2-4x faster than OpenBLAS at these shapes, like
    ``torch.mm``) and ``prefer_mkl``, else SciPy's BLAS (``scipy.linalg.cython_blas``, 32-bit
    integers)."""
    import ctypes
    import os

    sig = ctypes.CFUNCTYPE(None, *([ctypes.c_int64] * 13))
    try:
        if not prefer_mkl:
            raise ImportError("SciPy's BLAS requested")
        import torch

        lib = ctypes.CDLL(os.path.join(os.path.dirname(torch.__file__), "lib",
                                       "libtorch_cpu.so"))
        fn = sig(ctypes.cast(lib.dgemm_64_, ctypes.c_void_p).value)
        local = lib.MKL_Set_Num_Threads_Local  # C interface (int by value)
        local.argtypes, local.restype = [ctypes.c_int], ctypes.c_int
        return fn, np.int64, local
    except (OSError, AttributeError, ImportError):
        from scipy.linalg import cython_blas

        return sig(_capsule_address(cython_blas, "dgemm")), np.int32, None


def _capsule_address(module, name: str) -> int:
    """Address of the C function ``name`` exported by a Cython module's ``__pyx_capi__``."""
    import ctypes

    cap = module.__pyx_capi__[name]
    api = ctypes.pythonapi
    api.PyCapsule_GetName.restype = ctypes.c_char_p
    api.PyCapsule_GetName.argtypes = [ctypes.py_object]
    api.PyCapsule_GetPointer.restype = ctypes.c_void_p
    api.PyCapsule_GetPointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return api.PyCapsule_GetPointer(cap, api.PyCapsule_GetName(cap))


DGEMM, BLAS_INT, MKL_SET_LOCAL_THREADS = _find_dgemm()


def _find_dposv():
    """LAPACK ``dposv`` of SciPy (``scipy.linalg.cython_lapack``: the routine that
    ``scipy.linalg.lapack.dposv`` wraps) as a function pointer, and its integer dtype."""
    import ctypes

    from scipy.linalg import cython_lapack

    sig = ctypes.CFUNCTYPE(None, *([ctypes.c_int64] * 8))
    return sig(_capsule_address(cython_lapack, "dposv")), np.int32


DPOSV, LAPACK_INT = _find_dposv()


@njit(cache=True)
def premise_update_adam(c, ls, g, m, v, lr, b1, b2, eps, bc1, bc2):
    """Adam step (torch.optim.Adam's formula, in the operation order of the NumPy workspace) on the
    flat premise vector ``[c, ls]`` in place; ``bc1 = 1 - b1**t``, ``bc2 = 1 - b2**t``."""
    k = c.size
    cf = c.reshape(-1)
    lf = ls.reshape(-1)
    for i in range(g.size):
        gi = g[i]
        m[i] = m[i] * b1 + gi * (1.0 - b1)
        v[i] = v[i] * b2 + (gi * gi) * (1.0 - b2)
        upd = m[i] / (math.sqrt(v[i] * (1.0 / bc2)) + eps) * (lr / bc1)
        if i < k:
            cf[i] -= upd
        else:
            lf[i - k] -= upd


@njit(cache=True)
def premise_update_normalised(c, ls, g, step):
    """MATLAB's step ``-step * g / ||g||``; no step when ``||g||`` is 0 or not finite.
    Returns whether a step was taken."""
    s = 0.0
    for i in range(g.size):
        s += g[i] * g[i]
    norm = math.sqrt(s)
    if not (norm > 0.0 and math.isfinite(norm)):
        return False
    f = step / norm
    k = c.size
    cf = c.reshape(-1)
    lf = ls.reshape(-1)
    for i in range(g.size):
        if i < k:
            cf[i] -= g[i] * f
        else:
            lf[i - k] -= g[i] * f
    return True


@njit(cache=True)
def membership_args(XT, c, ls, mfs, inv_s, z, e):
    """``z[k, j, b] = (x[k, b] - c[k, j]) / sigma[k, j]`` and the softmax argument
    ``e[k, j, b] = -(z^2 - min_j z^2) / 2`` for the real MF slots ``j < mfs[k]`` (padded slots of
    ``e`` keep the ``-inf`` they were given, so that ``exp`` gives 0 there)."""
    n, B = XT.shape
    emin = np.empty(B)
    for k in range(n):
        mk = mfs[k]
        x = XT[k]
        for j in range(mk):
            s = math.exp(-ls[k, j])
            inv_s[k, j] = s
            cj = c[k, j]
            zr = z[k, j]
            er = e[k, j]
            for b in range(B):
                t = (x[b] - cj) * s
                zr[b] = t
                er[b] = t * t
        er = e[k, 0]
        for b in range(B):
            emin[b] = er[b]
        for j in range(1, mk):
            er = e[k, j]
            for b in range(B):
                emin[b] = min(emin[b], er[b])
        for j in range(mk):
            er = e[k, j]
            for b in range(B):
                er[b] = (er[b] - emin[b]) * -0.5


_BLOCK = 128  # samples per block of the row program: its work rows stay in L1/L2


@njit(cache=True)
def grid_forward(e, mfs, W, S, prog, o_W, o_L, nL, o_R, nR, o_U, U, H, G, gidx, diag_factor,
                 diag_add, XY, b, dgemm, ints, chars, ab):
    """Normalised firing strengths, Gram matrix and ``Phi^T Y`` of a grid rule base, in one
    pass over blocks of ``_BLOCK`` samples.

    ``e[k, j, b]`` holds the unnormalised memberships (``exp`` of :func:`membership_args`;
    only the real slots ``j < mfs[k]`` are read).  Per block, the normalised memberships and
    the constant rows ``U`` are written into the block scratch ``S`` [rows, _BLOCK], then the
    row program runs on it: ``S[prog[t, 0]] = prod_f S[prog[t, f]]`` over the sources
    ``f >= 1`` that are ``>= 0`` (the MF pair products, the staged Kronecker products, the
    firing strengths ``W`` at rows ``o_W..``, the Kronecker factors ``QL`` at ``o_L..`` and
    ``QR`` at ``o_R..``); ``W`` is copied out to the full-length ``W`` [R, B] and
    ``H += QL QR^T`` is accumulated by BLAS ``dgemm`` (``dgemm`` is a Fortran ``dgemm``
    function pointer; ``ints`` its integer arguments' storage, in the BLAS integer width;
    ``chars`` = ``b"TNN"``; ``ab`` = ``[1, beta]``).  The scratch never leaves cache, and no
    full-length Kronecker rows are formed.  Then ``H`` is scattered into the upper triangle of
    ``G`` (``gidx``: the entries of :func:`assemble_gram`'s map on the upper triangle, row by
    row; then ``G_jj = G_jj * diag_factor + diag_add``) and
    ``b = W XY`` (``Phi^T Y`` as [R, (n+1) n_out]) by ``dgemm``."""
    n, M, B = e.shape
    R = W.shape[0]
    nf = prog.shape[1]
    nq = U.shape[0]
    ssum = np.empty(_BLOCK)
    pS = S.ctypes.data
    rowb = S.shape[1] * 8  # bytes per scratch row
    for b0 in range(0, B, _BLOCK):
        nb = min(B, b0 + _BLOCK) - b0
        b1 = b0 + nb
        for k in range(n):
            mk = mfs[k]
            er = e[k, 0, b0:b1]
            for bb in range(nb):
                ssum[bb] = er[bb]
            for j in range(1, mk):
                er = e[k, j, b0:b1]
                for bb in range(nb):
                    ssum[bb] += er[bb]
            for bb in range(nb):
                ssum[bb] = 1.0 / ssum[bb]
            for j in range(mk):
                er = e[k, j, b0:b1]
                sr = S[k * M + j]
                for bb in range(nb):
                    sr[bb] = er[bb] * ssum[bb]
        for q in range(nq):
            ur = U[q, b0:b1]
            sr = S[o_U + q]
            for bb in range(nb):
                sr[bb] = ur[bb]
        for t in range(prog.shape[0]):
            d = prog[t, 0]
            s0 = prog[t, 1]
            if nf > 2 and prog[t, 2] >= 0:
                s1 = prog[t, 2]
                for bb in range(_BLOCK):
                    S[d, bb] = S[s0, bb] * S[s1, bb]
                for f in range(3, nf):
                    sf = prog[t, f]
                    if sf < 0:
                        break
                    for bb in range(_BLOCK):
                        S[d, bb] *= S[sf, bb]
            else:
                for bb in range(_BLOCK):
                    S[d, bb] = S[s0, bb]
        for r in range(R):
            wr = W[r, b0:b1]
            sr = S[o_W + r]
            for bb in range(nb):
                wr[bb] = sr[bb]
        # H (C, [nL, nR]) += QL QR^T: in Fortran terms H^T = QR^T-as-stored^T ... i.e.
        # C[nR, nL] = op_T(QR as F [_BLOCK, nR]) op_N(QL as F [_BLOCK, nL])
        ints[0] = nR
        ints[1] = nL
        ints[2] = nb
        ints[3] = S.shape[1]
        ab[1] = 0.0 if b0 == 0 else 1.0
        dgemm(chars.ctypes.data, chars[1:].ctypes.data, ints.ctypes.data, ints[1:].ctypes.data,
              ints[2:].ctypes.data, ab.ctypes.data, pS + o_R * rowb, ints[3:].ctypes.data,
              pS + o_L * rowb, ints[3:].ctypes.data, ab[1:].ctypes.data, H.ctypes.data,
              ints.ctypes.data)
    P = G.shape[0]
    Hf = H.reshape(-1)
    t = 0
    for i in range(P):  # gidx: the upper triangle only, row by row (int32)
        for j in range(i, P):
            G[i, j] = Hf[gidx[t]]
            t += 1
    for j in range(P):
        G[j, j] = G[j, j] * diag_factor + diag_add
    # b (C, [R, m]) = W XY: in Fortran terms b^T[m, R] = XY^T[m, B] W^T[B, R]
    m = XY.shape[1]
    ints[4] = m
    ints[5] = R
    ints[6] = B
    ab[1] = 0.0
    dgemm(chars[1:].ctypes.data, chars[2:].ctypes.data, ints[4:].ctypes.data,
          ints[5:].ctypes.data, ints[6:].ctypes.data, ab.ctypes.data, XY.ctypes.data,
          ints[4:].ctypes.data, W.ctypes.data, ints[6:].ctypes.data, ab[1:].ctypes.data,
          b.ctypes.data, ints[4:].ctypes.data)


@njit(cache=True)
def assemble_gram(H, gidx, G, diag_factor, diag_add, full):
    """``G.flat[p] = H.flat[gidx[p]]`` (the Kronecker entries scattered into ``Phi^T Phi``;
    only the upper triangle ``i <= j`` unless ``full``: the triangle LAPACK reads), then
    ``G_jj = G_jj * diag_factor + diag_add`` (the relative ridge and a zero-pivot guard)."""
    P = G.shape[0]
    Hf = H.reshape(-1)
    for i in range(P):
        for j in range(0 if full else i, P):
            G[i, j] = Hf[gidx[i * P + j]]
    for j in range(P):
        G[j, j] = G[j, j] * diag_factor + diag_add


@njit(cache=True, fastmath=_REDUCE)
def outputs_and_gradient(theta, cons, W, xtT, YT, z, inv_s, rule_mf, mfs, y, err, grad,
                         want_grad, C_oi, C_ro, T, g, s, dlm, dgemm, ints, chars, ab):
    """Consequents ``cons[o, r, i] = theta[r (n+1) + i, o]`` (skipped for an empty ``theta``),
    outputs ``y``, residual ``err = y - Y`` and, when ``want_grad``, the closed-form premise
    gradient ``grad = [dE/dc, dE/dlog_sigma]`` of ``E = mean((y - Y)^2)``.  Returns the sum of
    squared residuals.  ``C_oi`` [n_out (n+1), R], ``C_ro`` (its transpose), ``T``
    [n_out (n+1), B], ``g`` [R, B], ``s`` [B] and ``dlm`` [n, M, B] are work buffers; the two
    matrix products go through the Fortran ``dgemm`` pointer (see :func:`grid_forward`;
    ``ints`` is work storage of the BLAS integer width).

    ``y[o] = sum_i xt_i T[o, i]`` with ``T[o, i] = sum_r cons[o, r, i] W_r`` (one matrix
    product); ``dy = 2 err / (B n_out)``; ``g_r = sum_{o, i} cons[o, r, i] dy_o xt_i`` (one
    matrix product); ``dE/dlog w_r = W_r (g_r - sum_o dy_o y_o)``;
    ``dE/dlog mu[k, j] = sum_{r: j(r, k) = j} dE/dlog w_r``; with ``log mu = -z^2 / 2``:
    ``dE/dc = sum_b dE/dlog mu z / sigma``, ``dE/dlog sigma = sum_b dE/dlog mu z^2``."""
    n_out, R, n1 = cons.shape
    n = n1 - 1
    B = W.shape[1]
    M = z.shape[1]
    if theta.shape[0] > 0:
        for o in range(n_out):
            for r in range(R):
                for i in range(n1):
                    cons[o, r, i] = theta[r * n1 + i, o]
    for o in range(n_out):
        for r in range(R):
            for i in range(n1):
                C_oi[o * n1 + i, r] = cons[o, r, i]
                C_ro[r, o * n1 + i] = cons[o, r, i]
    # T = C_oi W; Fortran terms: T^T [B, m] = W^T [B, R] C_oi^T [R, m]
    ints[0] = B
    ints[1] = n_out * n1
    ints[2] = R
    ab[1] = 0.0
    dgemm(chars[1:].ctypes.data, chars[2:].ctypes.data, ints.ctypes.data, ints[1:].ctypes.data,
          ints[2:].ctypes.data, ab.ctypes.data, W.ctypes.data, ints.ctypes.data,
          C_oi.ctypes.data, ints[2:].ctypes.data, ab[1:].ctypes.data, T.ctypes.data,
          ints.ctypes.data)
    sse = 0.0
    for o in range(n_out):
        yr = y[o]
        t = T[o * n1 + n]
        for b in range(B):
            yr[b] = t[b]
        for i in range(n):
            t = T[o * n1 + i]
            xr = xtT[i]
            for b in range(B):
                yr[b] += t[b] * xr[b]
        er = err[o]
        tr = YT[o]
        for b in range(B):
            d = yr[b] - tr[b]
            er[b] = d
            sse += d * d
    if not want_grad:
        return sse
    scale = 2.0 / (B * n_out)
    s[:] = 0.0
    DX = T  # reused: DX[o, i] = dy_o xt_i
    for o in range(n_out):
        er = err[o]
        yr = y[o]
        for b in range(B):
            s[b] += (er[b] * scale) * yr[b]
        for i in range(n1):
            dr = DX[o * n1 + i]
            xr = xtT[i]
            for b in range(B):
                dr[b] = (er[b] * scale) * xr[b]
    # g = C_ro DX; Fortran terms: g^T [B, R] = DX^T [B, m] C_ro^T [m, R]
    dgemm(chars[1:].ctypes.data, chars[2:].ctypes.data, ints.ctypes.data, ints[2:].ctypes.data,
          ints[1:].ctypes.data, ab.ctypes.data, DX.ctypes.data, ints.ctypes.data,
          C_ro.ctypes.data, ints[1:].ctypes.data, ab[1:].ctypes.data, g.ctypes.data,
          ints.ctypes.data)
    dlm[:] = 0.0
    for r in range(R):
        gr = g[r]
        wr = W[r]
        for b in range(B):
            gr[b] = wr[b] * (gr[b] - s[b])
        for k in range(n):
            dr = dlm[k, rule_mf[r, k]]
            for b in range(B):
                dr[b] += gr[b]
    nM = n * M
    for k in range(n):
        for j in range(M):
            if j >= mfs[k]:
                grad[k * M + j] = 0.0
                grad[nM + k * M + j] = 0.0
                continue
            dr = dlm[k, j]
            zr = z[k, j]
            sc = 0.0
            sl = 0.0
            for b in range(B):
                t = dr[b] * zr[b]
                sc += t
                sl += t * zr[b]
            grad[k * M + j] = sc * inv_s[k, j]
            grad[nM + k * M + j] = sl
    return sse


@njit(cache=True)
def solve_and_outputs(dposv, lints, lchar, G, b, no_theta, cons, W, xtT, YT, z, inv_s, rule_mf,
                      mfs, y, err, grad, C_oi, C_ro, T, g, s, dlm, dgemm, ints, chars, ab):
    """The least-squares step after :func:`grid_forward`: ``cons[o, r, i] = b[r, i n_out + o]``
    (``Phi^T Y`` in the layout of the consequents, which is LAPACK's column-major
    ``[P, n_out]``), LAPACK ``dposv`` (Cholesky factor and solve in one call; ``dposv`` is a
    function pointer, ``lints`` work storage of the LAPACK integer width, ``lchar`` = ``b"L"``)
    in place on ``G`` (its upper triangle in C order is the lower triangle LAPACK reads) and
    ``cons``, then :func:`outputs_and_gradient` at the new consequents (``no_theta``: an empty
    ``[0, n_out]`` array, as consequents are already in place).  Returns
    ``(info, sse)``; ``info != 0``: the factorisation failed (``sse`` is then 0 and the
    outputs are not computed)."""
    n_out, R, n1 = cons.shape
    for r in range(R):
        for i in range(n1):
            for o in range(n_out):
                cons[o, r, i] = b[r, i * n_out + o]
    P = G.shape[0]
    lints[0] = P
    lints[1] = n_out
    lints[2] = 0
    dposv(lchar.ctypes.data, lints.ctypes.data, lints[1:].ctypes.data, G.ctypes.data,
          lints.ctypes.data, cons.ctypes.data, lints.ctypes.data, lints[2:].ctypes.data)
    info = int(lints[2])
    if info != 0:
        return info, 0.0
    sse = outputs_and_gradient(no_theta, cons, W, xtT, YT, z, inv_s, rule_mf, mfs, y, err, grad,
                               True, C_oi, C_ro, T, g, s, dlm, dgemm, ints, chars, ab)
    return info, sse
