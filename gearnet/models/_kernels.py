"""Compiled (numba) kernels of the hybrid ANFIS epoch on a grid rule base.

Used by :class:`gearnet.models.hybrid._NumbaGridEpoch`; importing this module fails with
``ImportError`` when numba is not installed, and the trainer then runs the NumPy epoch.

Layout: everything is batch-last (``[..., B]``, C-contiguous), so each inner loop runs over the
samples and vectorises.  All arithmetic is float64.  The kernels are single-threaded (no
``parallel=True``), so their results do not depend on the thread count.  The reductions over
the samples (training error, premise gradient) are compiled with ``reassoc`` (and ``contract``,
i.e. FMA) so that LLVM can vectorise them; this changes only the order of the float64 additions
(a fixed order for a given machine, hence bit-reproducible from run to run).  No other
fast-math flag is used: NaN/inf semantics, division and ``exp`` are IEEE.

``exp`` itself is left to NumPy between two kernels: numba calls the scalar libm ``exp``, which
is about 5x slower here than NumPy's SIMD loop.

The row program (:func:`row_products`) computes rows of one work array ``A`` as products of
earlier rows: the normalised firing strengths ``W[r] = prod_k mubar[k, j(r, k)]`` and the two
Kronecker factors ``QL``, ``QR`` of the Gram matrix (see :class:`~gearnet.models.hybrid._FastEpoch`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_REDUCE = {"reassoc", "contract"}


@njit(cache=True)
def premise_update_adam(c, ls, g, m, v, lr, b1, b2, eps, bc1, bc2):
    """Adam step (torch.optim.Adam's formula, in the operation order of the NumPy epoch) on the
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


_BLOCK = 128  # samples per block of the row program (its source rows stay in L1)


@njit(cache=True)
def row_products(mu, mfs, A, prog):
    """Normalise the memberships ``mu[k, :mfs[k], b]`` (``exp`` of :func:`membership_args`) to
    sum 1 over ``j``, then run the row program: ``A[prog[t, 0]] = prod_f A[prog[t, f]]`` over
    the sources ``f >= 1`` that are ``>= 0``, in order (``mu`` is the first rows of ``A``).
    Runs over blocks of samples so that the rows a block reads are still in cache."""
    n, M, B = mu.shape
    nf = prog.shape[1]
    ssum = np.empty(_BLOCK)
    for b0 in range(0, B, _BLOCK):
        b1 = min(B, b0 + _BLOCK)
        nb = b1 - b0
        for k in range(n):
            mk = mfs[k]
            r = mu[k, 0, b0:b1]
            for b in range(nb):
                ssum[b] = r[b]
            for j in range(1, mk):
                r = mu[k, j, b0:b1]
                for b in range(nb):
                    ssum[b] += r[b]
            for b in range(nb):
                ssum[b] = 1.0 / ssum[b]
            for j in range(mk):
                r = mu[k, j, b0:b1]
                for b in range(nb):
                    r[b] *= ssum[b]
        for t in range(prog.shape[0]):
            dst = A[prog[t, 0], b0:b1]
            s0 = A[prog[t, 1], b0:b1]
            if nf > 2 and prog[t, 2] >= 0:
                s1 = A[prog[t, 2], b0:b1]
                for b in range(nb):
                    dst[b] = s0[b] * s1[b]
                for f in range(3, nf):
                    if prog[t, f] < 0:
                        break
                    sf = A[prog[t, f], b0:b1]
                    for b in range(nb):
                        dst[b] *= sf[b]
            else:
                for b in range(nb):
                    dst[b] = s0[b]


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
                         want_grad, C_oi, C_ro, T, g, s, dlm):
    """Consequents ``cons[o, r, i] = theta[r (n+1) + i, o]`` (skipped for an empty ``theta``),
    outputs ``y``, residual ``err = y - Y`` and, when ``want_grad``, the closed-form premise
    gradient ``grad = [dE/dc, dE/dlog_sigma]`` of ``E = mean((y - Y)^2)``.  Returns the sum of
    squared residuals.  ``C_oi`` [n_out (n+1), R], ``C_ro`` (its transpose), ``T``
    [n_out (n+1), B], ``g`` [R, B], ``s`` [B] and ``dlm`` [n, M, B] are work buffers.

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
    np.dot(C_oi, W, T)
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
    np.dot(C_ro, DX, g)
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
