"""The fast path of the hybrid ANFIS epoch: float64 CPU tensors, NumPy/LAPACK on reused buffers.

:class:`~gearnet.models.anfis.hybrid.HybridTrainer` (``hybrid.py``) holds the reference: the same
epoch (least-squares consequents + one premise gradient step) written in torch, which runs for
every other dtype, device and for ``ridge=0``, and against which ``tests/test_anfis_fast.py``
checks both implementations here.  The trainer picks the workspace; this module does not import
``hybrid.py``.

* :class:`FastEpoch`, any rule base: forms ``Phi`` and its Gram matrix by one matrix product,
  Cholesky by LAPACK in place, outputs and the closed-form premise gradient in NumPy.  It serves
  clustered rule bases (``rules="cluster"``) and grids when numba is not importable.
* :class:`NumbaGridEpoch`, full grid rule bases: the compiled kernels of ``_kernels.py``, with the
  Gram matrix built from its Kronecker structure in blocks of samples.

Measured with ``make bench BENCH=anfis`` (one thread; all its tasks are grid rule bases), the
numba epoch was 2.4-4.6x faster than a NumPy epoch with the same Kronecker-factored Gram (a chain
of ``torch.mul`` stages on preallocated buffers): sinc 16223 vs 3485 epochs/s, Mackey-Glass 6731
vs 2352, iris 12150 vs 2766, gearbox 4089 vs 1683, gearbox (rms/kurtosis/crest) 3121 vs 1629.
That NumPy Kronecker epoch was therefore dropped: grids run through numba, and without numba
through the general path, which needs no grid-specific code.  For clustered rule bases the
general path is 1.36-1.52x faster than the torch reference (iris, 16 clusters: 1651 vs 1103
epochs/s; 628 x 3, 27 clusters: 544 vs 400; 2000 x 8, 32 clusters: 54 vs 36).

Both solve the ridge normal equations directly by Cholesky every epoch (no iterative or
warm-started approximation): the consequents are the ridge least-squares optimum to the
accuracy of a backward-stable Cholesky solve.  A failed factorisation or a non-finite fit
returns None, and the trainer then solves rank-revealing.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import torch
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dpotrs as _dpotrs

from gearnet.models.anfis.layer import ANFISLayer

__all__ = ["FastEpoch", "NumbaGridEpoch", "compiled_kernels"]

try:  # compiled kernels of the grid epoch (numba); without numba FastEpoch runs
    from gearnet.models.anfis import _kernels as _nbk
except ImportError:  # pragma: no cover - numba is a dependency, but stay usable without it
    _nbk = None


def compiled_kernels() -> list[str]:
    """The numba kernels of the grid epoch compiled (or loaded from numba's cache) in this process.

    Returns
    -------
    list of str
        Names of the kernels of :mod:`gearnet.models.anfis._kernels` holding a compiled
        signature, sorted; empty before the first grid epoch (or ``gearnet warmup``) and without
        numba.
    """
    if _nbk is None:
        return []
    return sorted(name for name, f in vars(_nbk).items() if getattr(f, "signatures", None))


def _is_full_grid(L: ANFISLayer) -> bool:
    """Whether the rule base is the full grid over ``L.n_mfs`` in C order (the Kronecker
    structure :class:`NumbaGridEpoch` relies on)."""
    mfs = [int(m) for m in L.n_mfs]
    return L.rules == "grid" and np.array_equal(
        L.rule_mf.numpy(),
        np.array(list(itertools.product(*[range(m) for m in mfs])),
                 dtype=np.int64).reshape(L.n_rules, L.n_inputs))


class FastEpoch:
    """One hybrid epoch on float64 CPU tensors in NumPy, with the BLAS/LAPACK calls on
    preallocated buffers.  Built once per (layer storage, X, Y) and reused every epoch.

    Arrays are stored batch-last (``z[i, j, b]``, ``W[r, b]``) so that every elementwise NumPy
    operation runs over long contiguous rows.  The regressors ``Phi[r (n+1) + i, b] = W[r, b]
    xt[i, b]`` (``xt = [x, 1]``) are formed and ``Phi^T Phi`` is one matrix product;
    ``Phi^T Y = W (xt (x) Y)`` is one ``[R, B] x [B, (n+1) n_out]`` product (``xt (x) Y`` is
    precomputed); the outputs are ``y[o, b] = sum_i xt[i, b] T[o, i, b]`` with
    ``T = cons[o, :, i] @ W``.  Products whose inner dimension is the batch go through torch
    (MKL: 2-4x faster than OpenBLAS at these shapes); the Cholesky factorisation is LAPACK
    ``dpotrf`` in place on the Gram buffer; the rest is NumPy.
    """

    #: whether the Gram matrix comes from the Kronecker structure of a grid (NumbaGridEpoch)
    grid = False

    def __init__(self, layer: ANFISLayer, X: torch.Tensor, Y: torch.Tensor, ridge: float):
        L = self.layer = layer
        Xn = np.array(X.numpy(), dtype=np.float64, order="C")
        Yn = np.array(Y.numpy(), dtype=np.float64, order="C")
        B, n = Xn.shape
        n_out = Yn.shape[1]
        R, M, n1 = L.n_rules, L.m_max, L.n_inputs + 1
        P = R * n1
        self.B, self.n, self.n_out, self.R, self.M, self.n1, self.P = B, n, n_out, R, M, n1, P
        self.ridge = float(ridge)
        self.X_src, self.X_ver, self.Y_src, self.Y_ver = X, X._version, Y, Y._version
        self.Xc, self.Yc = Xn, Yn
        self.XT = np.ascontiguousarray(Xn.T)[:, None, :]  # [n, 1, B]
        self.YT = np.ascontiguousarray(Yn.T)  # [n_out, B]
        xtT = np.ones((n1, B))
        xtT[:n] = Xn.T
        self.xtT = xtT
        self.XYn = (np.ascontiguousarray(xtT.T)[:, :, None] * Yn[:, None, :]).reshape(
            B, n1 * n_out)  # xt (x) Y
        self.ptrs = self._ptrs(L)
        self.params = (L.centres, L.log_sigma, L.consequents)
        self.c = L.centres.detach().numpy()
        self.ls = L.log_sigma.detach().numpy()
        self.cons = L.consequents.detach().numpy()
        self.y = np.empty((n_out, B))
        self.err = np.empty((n_out, B))
        self.G = np.empty((P, P))
        self.b = np.empty((R, n1 * n_out))
        self.W = np.empty((R, B))
        self.valid = False  # True while the cached forward state matches the parameters
        self._buffers()

    def _buffers(self) -> None:
        """The buffers of this class's epoch (after the common ones of ``__init__``)."""
        L, B, n, n_out, R, M, n1, P = (self.layer, self.B, self.n, self.n_out, self.R, self.M,
                                       self.n1, self.P)
        self.XY = torch.from_numpy(self.XYn)
        self.consT = self.cons.reshape(n_out, P).T  # [P, n_out] view: theta is written through it
        # consequents as [n_out, n1, R] and [R, n_out, n1] (copies, refreshed after every solve)
        self.cons_oir = np.empty((n_out, n1, R))
        self.cons_roi = np.empty((R, n_out, n1))
        self.sel = np.ascontiguousarray(L.selection.numpy())  # [n M, R]
        self.selT = np.ascontiguousarray(self.sel.T)  # [R, n M]
        self.z = np.empty((n, M, B))
        self.T = np.empty((n_out, n1, B))  # T[o, i, b] = sum_r cons[o, r, i] W[r, b]
        self.DX = np.empty((n_out, n1, B))  # DX[o, i, b] = dE/dy[o, b] xt[i, b]
        self.dy = np.empty((n_out, B))
        self.gbuf = np.empty((R, B))
        self.sbuf = np.empty(B)
        self.dlm = np.empty((n * M, B))
        self.dz = np.empty((n, M, B))
        self.grad = np.empty(2 * n * M)
        self.grad_c = self.grad[: n * M].reshape(n, M)
        self.grad_ls = self.grad[n * M :].reshape(n, M)
        self.G_t = torch.from_numpy(self.G)
        self.Gdiag = self.G.reshape(-1)[:: P + 1]
        self.GF = self.G.T  # Fortran-ordered view of the same buffer
        self.b_t = torch.from_numpy(self.b)
        self.wmin = np.empty(B)
        self.wsum = np.empty(B)
        self.Phi = np.empty((R, n1, B))
        self.Phi_t = torch.from_numpy(self.Phi.reshape(P, B))
        self.W_t = torch.from_numpy(self.W)

    def same_params(self, L: ANFISLayer) -> bool:
        """Whether ``L`` is this workspace's layer with its parameters in the same storage."""
        c, s, q = self.params
        p = L._parameters  # not L.centres etc.: nn.Module.__getattr__ is slow per epoch
        return (L is self.layer and p.get("centres") is c and p.get("log_sigma") is s
                and p.get("consequents") is q and c.data_ptr() == self.ptrs[0]
                and s.data_ptr() == self.ptrs[1] and q.data_ptr() == self.ptrs[2])

    @staticmethod
    def _ptrs(L: ANFISLayer) -> tuple:
        return tuple(p.data_ptr() for p in (L.centres, L.log_sigma, L.consequents)) + (
            L.centres.dtype, tuple(L.consequents.shape))

    def matches(self, L: ANFISLayer, X: torch.Tensor, Y: torch.Tensor) -> bool:
        """Whether this workspace serves ``(L, X, Y)``: same layer storage and same data (by
        identity and version counter, else by value)."""
        if L is not self.layer or self._ptrs(L) != self.ptrs:
            return False
        for src, ref_src, ver, ref in ((X, self.X_src, self.X_ver, self.Xc),
                                       (Y, self.Y_src, self.Y_ver, self.Yc)):
            if src is ref_src and src._version == ver:
                continue
            if tuple(src.shape) != ref.shape or not np.array_equal(src.detach().numpy(), ref):
                return False
        return True

    # ------------------------------------------------------------------------------------
    def forward(self) -> None:
        """z and the normalised firing strengths ``W`` for the current premises."""
        self.inv_s = inv_s = np.exp(-self.ls)[:, :, None]
        z = np.subtract(self.XT, self.c[:, :, None], out=self.z)
        z *= inv_s
        q = self.selT @ (z * z).reshape(-1, self.B)  # -2 log w [R, B]
        W = self.W
        np.min(q, axis=0, out=self.wmin)
        np.subtract(self.wmin, q, out=W)
        W *= 0.5
        np.exp(W, out=W)
        W /= np.sum(W, axis=0, out=self.wsum)

    def gram(self) -> np.ndarray:
        """``Phi^T Phi`` into ``self.G`` (after :meth:`forward`)."""
        np.multiply(self.W[:, None, :], self.xtT[None, :, :], out=self.Phi)
        torch.mm(self.Phi_t, self.Phi_t.T, out=self.G_t)
        return self.G

    def solve(self) -> float | None:
        """Least-squares consequents for the current premises (after :meth:`forward`),
        written into the layer.  Returns the training RMSE, or None when Cholesky fails or
        the fit is not finite (the caller then solves rank-revealing)."""
        self.valid = False
        self.gram()
        d = self.Gdiag
        d *= 1.0 + self.ridge
        d += 1e-300  # a rule that never fires: zero column, zero pivot
        torch.mm(self.W_t, self.XY, out=self.b_t)  # Phi^T Y as [R, (n+1) n_out] = [P, n_out]
        # LAPACK dpotrf in place on G (symmetric, so its C-ordered buffer is a valid
        # Fortran-ordered matrix: no copy), then dpotrs
        factor, info = _dpotrf(self.GF, lower=1, clean=0, overwrite_a=1)
        if info != 0:
            return None
        theta, info = _dpotrs(factor, self.b.reshape(self.P, self.n_out), lower=1)
        if info != 0:  # pragma: no cover - dpotrs only fails on bad arguments
            return None
        self.consT[...] = theta
        rmse = self.outputs(refresh=False)
        if not math.isfinite(rmse):
            return None
        self.valid = True
        return rmse

    def forward_solve(self) -> float | None:
        """:meth:`forward` then :meth:`solve` (one epoch's least-squares step)."""
        self.forward()
        return self.solve()

    def outputs(self, refresh: bool = True) -> float:
        """Outputs ``y`` and residual ``err`` for the current consequents (after
        :meth:`forward`); returns the RMSE.  ``y[o, b] = sum_i xt[i, b] T[o, i, b]`` with
        ``T = cons[o, :, i] @ W`` (no ``[n_out, R, B]`` array)."""
        cons = self.cons  # [n_out, R, n1]
        np.copyto(self.cons_oir, cons.transpose(0, 2, 1))
        np.copyto(self.cons_roi, cons.transpose(1, 0, 2))
        T = self.T
        np.matmul(self.cons_oir, self.W, out=T)  # [n_out, n1, R] @ [R, B]
        T *= self.xtT
        np.sum(T, axis=1, out=self.y)
        err = np.subtract(self.y, self.YT, out=self.err)
        flat = err.reshape(-1)
        return math.sqrt(float(np.dot(flat, flat)) / flat.size)

    def gradient(self) -> np.ndarray:
        """``[d MSE / d centres, d MSE / d log_sigma]`` (flat; a view of a buffer), in closed
        form, for the state left by :meth:`forward` and :meth:`outputs`."""
        B, n_out = self.B, self.n_out
        dy = np.multiply(self.err, 2.0 / (B * n_out), out=self.dy)
        g, s = self.gbuf, self.sbuf
        # g[r, b] = dE/dW = sum_{o, i} cons[o, r, i] dy[o, b] xt[i, b]
        DX = np.multiply(dy[:, None, :], self.xtT, out=self.DX)
        np.matmul(self.cons_roi.reshape(self.R, -1), DX.reshape(-1, B), out=g)
        if n_out == 1:
            np.multiply(dy[0], self.y[0], out=s)
        else:
            np.einsum("ob,ob->b", dy, self.y, out=s)
        g -= s
        g *= self.W  # dE / d log w
        np.matmul(self.sel, g, out=self.dlm)  # dE / d log mu [n M, B]
        dz = np.multiply(self.dlm.reshape(self.z.shape), self.z, out=self.dz)
        np.sum(dz, axis=2, out=self.grad_c)
        self.grad_c *= self.inv_s[:, :, 0]
        dz *= self.z
        np.sum(dz, axis=2, out=self.grad_ls)
        return self.grad


@functools.lru_cache(maxsize=64)
def _numba_program(mfs: tuple, M: int, nq: int, off: tuple, split: int):
    """The row program of :func:`gearnet.models.anfis._kernels.grid_forward` for a full grid with
    ``mfs`` MFs per input (a pure function of the shape, so cached): ``(prog, (o_W, o_L, nL,
    o_R, nR, o_U))``, ``prog`` read-only."""
    n = len(mfs)
    R = math.prod(mfs)
    npairs = [int(off[k + 1] - off[k]) for k in range(n)]
    nS = int(off[-1])
    left = list(itertools.product(*[range(npairs[k]) for k in range(split)]))
    right = list(itertools.product(*[range(npairs[k]) for k in range(split, n)]))
    nL = len(left)
    nR = len(right) * nq if split < n else nq
    # rows of A: mubar [n M] | S pairs [nS] | partial Kronecker products of mubar
    # [nV] | W [R] | QL [nL] | QR [nR] | U [nq]
    o_S = n * M
    o_V = o_S + nS
    stages = [math.prod(mfs[: k + 1]) for k in range(1, n - 1)]  # mubar_0 (x) .. (x) mubar_k
    o_W = o_V + sum(stages)
    o_L = o_W + R
    o_R = o_L + nL
    o_U = o_R + (nR if split < n else 0)
    prog = []
    for k, m in enumerate(mfs):  # S rows: mubar[k, a] mubar[k, a2], a <= a2
        for a in range(m):
            for a2 in range(a, m):
                prog.append([o_S + len(prog), k * M + a, k * M + a2])
    # W = mubar_0 (x) mubar_1 (x) ... in stages (C order: the last input runs fastest)
    prev = [k0 for k0 in range(mfs[0])]  # rows of the current stage
    row = o_V
    for k in range(1, n):
        dst0 = o_W if k == n - 1 else row
        cur = []
        for p in prev:
            for a in range(mfs[k]):
                prog.append([dst0 + len(cur), p, k * M + a])
                cur.append(dst0 + len(cur))
        if k < n - 1:
            row += len(cur)
        prev = cur
    if n == 1:
        for a in range(mfs[0]):
            prog.append([o_W + a, a])
    for li, ps in enumerate(left):
        prog.append([o_L + li] + [o_S + int(off[k]) + p for k, p in enumerate(ps)])
    if split < n:
        for ri, ps in enumerate(right):
            srcs = [o_S + int(off[split + k]) + p for k, p in enumerate(ps)]
            for q in range(nq):
                prog.append([o_R + ri * nq + q] + srcs + [o_U + q])
    width = max(len(p) for p in prog)
    prog = np.array([p + [-1] * (width - len(p)) for p in prog], dtype=np.int64)
    prog.setflags(write=False)
    return prog, (o_W, o_L, nL, o_R if split < n else o_U, nR, o_U)


class NumbaGridEpoch(FastEpoch):
    """The epoch of :class:`FastEpoch` on a full grid rule base, with the elementwise work fused
    into compiled passes over the samples (:mod:`gearnet.models.anfis._kernels`).

    The Gram matrix comes from its Kronecker structure.  With the product t-norm on a full grid
    the normalised firing strength factorises into per-input normalised memberships,
    ``W_b = mubar_b1 (x) ... (x) mubar_bn`` (a softmax over rules of a sum of per-input
    log-memberships is the product of the per-input softmaxes).  Hence ``Phi^T Phi = sum_b
    (mubar_b1 mubar_b1^T) (x) ... (x) (mubar_bn mubar_bn^T) (x) (xt_b xt_b^T)``, whose distinct
    entries are indexed by one unordered MF pair per input and one unordered pair of ``xt``
    columns: one matrix product ``H = QL QR^T`` (``QL``: Kronecker product over the inputs
    ``< split`` of the pair products ``mubar_a mubar_a'``, ``a <= a'``; ``QR``: those of the
    inputs ``>= split`` times ``U[., b] = xt_i xt_j``, ``i <= j``; the split that materialises
    the fewest rows is used), scattered into ``Phi^T Phi`` by a precomputed index map
    (``gidx``).  Gearbox (628 x 108): 216 * 10 * 628 = 1.4 M multiply-adds, against 3.7 M for
    ``syrk``.  Per epoch:

    1. premise update (Adam or MATLAB's normalised step) on the flat premise vector;
    2. ``z``, the softmax arguments of the per-input memberships (one kernel), ``exp`` (NumPy's
       SIMD loop);
    3. one kernel over blocks of ``_kernels._BLOCK`` samples: normalised memberships, the row
       program on a block scratch (MF pair products, firing strengths ``W``, Kronecker factors
       ``QL``, ``QR``), ``H += QL QR^T`` per block by MKL ``dgemm``; then ``H`` scattered into
       ``Phi^T Phi`` with the ridge on the diagonal and ``Phi^T Y = W (xt (x) Y)``;
    4. one kernel: LAPACK ``dposv`` in place on ``Phi^T Phi`` and the consequents, then the
       outputs, residual, RMSE and the closed-form premise gradient at the new optimum (used by
       the next epoch's update).

    BLAS/LAPACK run single-threaded inside (MKL's thread-local setting), so the results do not
    depend on the thread count.
    """

    grid = True

    def _buffers(self) -> None:
        L, B, n, M, R, n1 = self.layer, self.B, self.n, self.M, self.R, self.n1
        if not _is_full_grid(L):
            raise ValueError("rules: NumbaGridEpoch needs a full grid rule base")
        self.mfs = mfs = [int(m) for m in L.n_mfs]
        self.mfs_a = np.asarray(mfs, dtype=np.int64)
        self.rule_mf = rule_mf = np.ascontiguousarray(L.rule_mf.numpy(), dtype=np.int64)
        # unordered MF pairs (a <= a') per input: pair_tab[k][a, a'] is the pair's number
        pair_tab, npairs = [], []
        for m in mfs:
            tab = np.full((M, M), -1, dtype=np.int64)
            cnt = 0
            for a in range(m):
                for a2 in range(a, m):
                    tab[a, a2] = tab[a2, a] = cnt
                    cnt += 1
            pair_tab.append(tab)
            npairs.append(cnt)
        self.pair_off = off = np.cumsum([0, *npairs])
        iq, jq = np.triu_indices(n1)
        nq = iq.size
        self.U = np.ascontiguousarray(self.xtT[iq] * self.xtT[jq])  # [nq, B]
        rows = [math.prod(npairs[:s]) + math.prod(npairs[s:]) * nq for s in range(1, n + 1)]
        self.split = 1 + int(np.argmin(rows))
        # index map of H (C order over (p_1..p_n, q)) into Phi^T Phi
        qtab = np.empty((n1, n1), dtype=np.int64)
        qtab[iq, jq] = qtab[jq, iq] = np.arange(nq)
        strides = np.cumprod([1, *npairs[::-1]])[:-1][::-1]  # C order over the inputs
        pidx = np.zeros((R, R), dtype=np.int64)
        for k in range(n):
            pidx += strides[k] * pair_tab[k][rule_mf[:, k][:, None], rule_mf[:, k][None, :]]
        idx = pidx[:, None, :, None] * nq + qtab[None, :, None, :]
        self.gidx = np.ascontiguousarray(idx.reshape(-1), dtype=np.int64)
        iu, ju = np.triu_indices(self.P)
        self.gidx_up = np.ascontiguousarray(self.gidx.reshape(self.P, self.P)[iu, ju],
                                            dtype=np.int32)
        self.prog, (o_W, o_L, nL, o_R, nR, o_U) = _numba_program(
            tuple(mfs), M, nq, tuple(int(v) for v in off), self.split)
        # block scratch of the row program (rows as in _numba_program, _BLOCK samples)
        self.S_blk = np.zeros((o_U + nq, _nbk._BLOCK))
        self.fwd_rows = (o_W, o_L, nL, o_R, nR)
        self.o_U = o_U
        self.H = np.empty((nL, nR))
        self.blas = (_nbk.DGEMM, np.zeros(8, dtype=_nbk.BLAS_INT),
                     np.frombuffer(b"TNN", dtype=np.uint8).copy(), np.array([1.0, 0.0]))
        self.oblas = (_nbk.DGEMM, np.zeros(8, dtype=_nbk.BLAS_INT),
                      np.frombuffer(b"TNN", dtype=np.uint8).copy(), np.array([1.0, 0.0]))
        self.lints = np.zeros(4, dtype=_nbk.LAPACK_INT)
        self.diag_factor = 1.0 + self.ridge
        self.lchar = np.frombuffer(b"L", dtype=np.uint8).copy()
        self.z = np.zeros((n, M, B))
        self.e = np.full((n, M, B), -np.inf)  # padded MF slots stay -inf: mubar = 0
        self.mu = np.zeros((n, M, B))
        self.inv_s2 = np.ones((n, M))
        self.no_theta = np.empty((0, self.n_out))
        self.XT2 = np.ascontiguousarray(self.XT[:, 0, :])
        self.grad = np.zeros(2 * n * M)
        self.grad_valid = False
        no = self.n_out
        self.work = (np.empty((no * n1, R)), np.empty((R, no * n1)), np.empty((no * n1, B)),
                     np.empty((R, B)), np.empty(B), np.empty((n, M, B)))

    def _forward(self) -> None:
        _nbk.membership_args(self.XT2, self.c, self.ls, self.mfs_a, self.inv_s2, self.z,
                             self.e)
        np.exp(self.e, out=self.mu)  # not in place: the padded slots of e stay -inf
        o_W, o_L, nL, o_R, nR = self.fwd_rows
        _nbk.grid_forward(self.mu, self.mfs_a, self.W, self.S_blk, self.prog, o_W, o_L, nL, o_R,
                          nR, self.o_U, self.U, self.H, self.G, self.gidx_up, self.diag_factor,
                          1e-300, self.XYn, self.b, *self.blas)
        self.grad_valid = False

    def _solve(self) -> float | None:
        self.valid = False
        # _forward() left the upper triangle of the C-ordered G (= the lower triangle of its
        # Fortran view, which LAPACK reads) with the ridge on the diagonal, and b = Phi^T Y;
        # one kernel: LAPACK dposv (Cholesky factor and solve in one call, in place on G and
        # on the consequents), outputs, residual and the premise gradient
        info, sse = _nbk.solve_and_outputs(
            _nbk.DPOSV, self.lints, self.lchar, self.G, self.b, self.no_theta, self.cons,
            self.W, self.xtT, self.YT, self.z, self.inv_s2, self.rule_mf, self.mfs_a, self.y,
            self.err, self.grad, *self.work, *self.oblas)
        if info != 0:
            return None
        rmse = math.sqrt(sse / self.err.size)
        if not math.isfinite(rmse):
            return None
        self.grad_valid = self.valid = True
        return rmse

    # MKL runs single-threaded inside the kernels, so that results do not depend on the
    # thread count (a thread-local setting, restored afterwards)
    def _one_thread(self, fn, *args):
        local = _nbk.MKL_SET_LOCAL_THREADS
        prev = local(1) if local is not None else None
        try:
            return fn(*args)
        finally:
            if local is not None:
                local(prev)

    def forward(self) -> None:
        """Memberships, firing strengths and the Kronecker-factored Gram matrix with the ridge
        (into ``G``) and ``Phi^T Y`` for the current premises, in the compiled kernels."""
        self._one_thread(self._forward)

    def solve(self) -> float | None:
        """Least-squares consequents (LAPACK ``dposv``, after :meth:`forward`) written into the
        layer, with the outputs and the premise gradient.  Returns the training RMSE, or None
        when Cholesky fails or the fit is not finite (the caller then solves rank-revealing)."""
        return self._one_thread(self._solve)

    def forward_solve(self) -> float | None:
        """:meth:`forward` then :meth:`solve` under one single-thread MKL setting (one epoch's
        least-squares step)."""
        local = _nbk.MKL_SET_LOCAL_THREADS  # written out: this is the per-epoch call
        prev = local(1) if local is not None else None
        try:
            self._forward()
            return self._solve()
        finally:
            if local is not None:
                local(prev)

    def gram(self) -> np.ndarray:
        """The full ``Phi^T Phi`` (no ridge) assembled into ``G`` from the factors of
        :meth:`forward` (for the tests; :meth:`solve` needs a fresh :meth:`forward` after it)."""
        _nbk.assemble_gram(self.H, self.gidx, self.G, 1.0, 0.0, True)
        return self.G

    def _outputs(self) -> float:
        return _nbk.outputs_and_gradient(
            self.no_theta, self.cons, self.W, self.xtT, self.YT, self.z, self.inv_s2,
            self.rule_mf, self.mfs_a, self.y, self.err, self.grad, True, *self.work,
            *self.oblas)

    def outputs(self, refresh: bool = True) -> float:
        """Outputs ``y``, residual ``err`` and the premise gradient for the current consequents
        (after :meth:`forward`); returns the RMSE.  ``refresh`` is accepted for the interface of
        :meth:`FastEpoch.outputs` and not used."""
        sse = self._one_thread(self._outputs)
        self.grad_valid = True
        return math.sqrt(sse / self.err.size)

    def gradient(self) -> np.ndarray:
        """``[d MSE / d centres, d MSE / d log_sigma]`` (flat; a view of a buffer) for the current
        state, from :meth:`outputs` when the last step did not leave it."""
        if not self.grad_valid:
            self.outputs()
        return self.grad

    def premise_update_normalised(self, g: np.ndarray, step: float) -> None:
        """MATLAB's step ``-step g / ||g||`` in place on the premises (none when ``||g||`` is 0
        or not finite)."""
        _nbk.premise_update_normalised(self.c, self.ls, g, step)
        self.valid = False

    def premise_update_adam(self, g: np.ndarray, m: np.ndarray, v: np.ndarray, lr: float,
                            t: int) -> None:
        """Adam step number ``t`` (moments ``m``, ``v`` updated in place) on the premises."""
        _nbk.premise_update_adam(self.c, self.ls, g, m, v, lr, 0.9, 0.999, 1e-8,
                                 1.0 - 0.9**t, 1.0 - 0.999**t)
        self.valid = False
