"""Training of :class:`~gearnet.models.anfis.ANFISLayer`: Jang's hybrid learning and pure gradient.

One objective for both hybrid steps: the mean squared error between the layer outputs and the
targets ``Y`` (for classification, one-hot targets with one output per class; for the paper's
regression mode, the numeric class code).  Each hybrid step

1. (from the second step on) moves the premise parameters (MF centres and log-widths) by one
   gradient step on that squared error, with the consequents held at their least-squares values;
2. recomputes the forward pass and solves the consequents of every rule and output by linear
   least squares in float64 (normal equations with a small ridge term, factorised directly by
   Cholesky every epoch; ``torch.linalg.lstsq(driver="gelsd")``, rank-revealing, when the ridge
   is 0 or Cholesky fails).

So after every step the consequents are the exact least-squares optimum for the current premises,
and the training error recorded for the step is the RMSE at that point -- the quantity MATLAB's
``anfis`` prints per epoch.  ``epochs`` steps perform ``epochs`` least-squares solves and
``epochs - 1`` premise updates, which is MATLAB's sequence up to where it stops.

Step-size rule ``"matlab"`` (Jang 1993, MATLAB ``anfisOptions`` defaults): the premise update is
``-k g / ||g||`` (``k`` is the length of the step in (centre, log-width) space, initially 0.01);
``k`` grows by 1.1 after four consecutive error decreases and shrinks by 0.9 after two consecutive
increase/decrease pairs, judged on a window of the last five errors which restarts after a change.
``"adam"`` applies Adam (``torch.optim.Adam``'s update rule and default betas, written out on one
flat premise vector to avoid optimizer overhead) to the same gradient instead.

The premise gradient is computed in closed form (no autograd graph); ``tests/test_anfis.py``
checks it against autograd.  For float64 CPU tensors the epoch runs in NumPy on reused buffers
(:class:`_FastEpoch`, with a Kronecker-factored Gram matrix for grid rule bases), and for grid
rule bases through compiled numba kernels (:class:`_NumbaGridEpoch`, ``_kernels.py``) when
numba imports; other dtypes and devices use the torch implementation below.
``tests/test_anfis_fast.py`` checks the three against each other.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from scipy.linalg.blas import dsyrk as _dsyrk
from scipy.linalg.lapack import dposv as _dposv
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dpotrs as _dpotrs

from gearnet.models.anfis import ANFISLayer

try:  # compiled kernels of the grid epoch (numba); without numba the NumPy epoch runs
    from gearnet.models import _kernels as _nbk
except ImportError:  # pragma: no cover - numba is a dependency, but stay usable without it
    _nbk = None

DEFAULT_RIDGE = 1e-10  # lambda_j = ridge * (Phi^T Phi)_jj


@dataclass
class MatlabStepSize:
    """Jang's / MATLAB's adaptive step size for the normalised premise gradient."""

    step: float = 0.01
    increase: float = 1.1
    decrease: float = 0.9
    window: list[float] = field(default_factory=list)

    def update(self, error: float) -> float:
        """Record this epoch's training error; adapt and return the step for the next update."""
        self.window.append(float(error))
        if len(self.window) > 5:
            self.window.pop(0)
        if len(self.window) == 5:
            d = [b - a for a, b in zip(self.window[:-1], self.window[1:], strict=True)]
            if all(x < 0 for x in d):
                self.step *= self.increase
                self.window = self.window[-1:]
            elif d[0] > 0 and d[1] < 0 and d[2] > 0 and d[3] < 0:
                self.step *= self.decrease
                self.window = self.window[-1:]
        return self.step


class _OneSlot:
    """Remembers one value for one tensor object (identity, not equality)."""

    def __init__(self, key, value) -> None:
        self.key, self.value = key, value

    def get(self, key):
        return self.value if key is self.key and key is not None else None


def _check_finite(name: str, t: torch.Tensor) -> None:
    if not bool(torch.isfinite(t).all()):
        raise ValueError(f"{name}: contains NaN or inf; expected finite values")


def _kron_plan(first: np.ndarray, factors: list[np.ndarray]) -> tuple[list, np.ndarray]:
    """Row-wise Kronecker (Khatri-Rao) product ``first (x) f_1 (x) ... `` of ``[rows, B]``
    arrays as a list of ``torch.mul(a, b, out=out)`` stages on preallocated buffers (torch
    views of the NumPy arrays, so the stages see the arrays' current values).  Returns the
    stages and the result ``[prod(rows), B]`` (``first`` itself when there are no factors)."""
    plan, prev = [], first
    for f in factors:
        out = np.empty((prev.shape[0], f.shape[0], f.shape[1]))
        plan.append((torch.from_numpy(prev)[:, None, :], torch.from_numpy(f)[None, :, :],
                     torch.from_numpy(out)))
        prev = out.reshape(-1, f.shape[1])
    return plan, prev


def _is_full_grid(L: ANFISLayer) -> bool:
    """Whether the rule base is the full grid over ``L.n_mfs`` in C order (the Kronecker
    structure the grid epochs rely on)."""
    mfs = [int(m) for m in L.n_mfs]
    return L.rules == "grid" and np.array_equal(
        L.rule_mf.numpy(),
        np.array(list(itertools.product(*[range(m) for m in mfs])),
                 dtype=np.int64).reshape(L.n_rules, L.n_inputs))


class _FastEpoch:
    """One hybrid epoch on float64 CPU tensors in NumPy, with the BLAS/LAPACK calls on
    preallocated buffers.  Built once per (layer storage, X, Y) and reused every epoch.

    Arrays are stored batch-last (``z[i, j, b]``, ``wbar[r, b]``) so that every elementwise
    NumPy operation runs over long contiguous rows.  The regressors
    ``Phi[b, r (n+1) + i] = wbar[b, r] xt[b, i]`` (``xt = [x, 1]``) are never formed for a grid
    rule base:

    * ``Phi^T Y = wbar^T (xt (x) Y)``: one ``[R, B] x [B, (n+1) n_out]`` product (``xt (x) Y`` is
      precomputed);
    * outputs ``y[o, b] = sum_r wbar[r, b] F[o, r, b]`` with ``F = consequents @ xt^T``
      (``F`` is reused by the next premise gradient);
    * the Gram matrix.  With the product t-norm on a full grid the normalised firing strength
      factorises into per-input normalised memberships, ``wbar_b = mubar_b1 (x) ... (x)
      mubar_bn`` (a softmax over rules of a sum of per-input log-memberships is the product of
      the per-input softmaxes).  Hence ``Phi^T Phi = sum_b (mubar_b1 mubar_b1^T) (x) ... (x)
      (mubar_bn mubar_bn^T) (x) (xt_b xt_b^T)``, whose distinct entries are indexed by one
      unordered MF pair per input and one unordered pair of ``xt`` columns.  They are one
      matrix product ``H = Q U^T`` (``Q[., b]``: Kronecker product over inputs of the pair
      products ``mubar_a mubar_a'``, ``a <= a'``; ``U[., b] = xt_i xt_j``, ``i <= j``),
      scattered into ``Phi^T Phi`` by a precomputed index map.  Gearbox (628 x 108):
      216 * 10 * 628 = 1.4 M multiply-adds, against 3.7 M for ``syrk``.

    Other rule bases (clusters) form ``Phi`` and its Gram matrix by one matrix product.
    Products whose inner dimension is the batch go through torch (MKL: 2-4x faster than
    OpenBLAS at these shapes); the Cholesky factorisation is LAPACK ``dpotrf`` in place on the
    Gram buffer; the rest is NumPy.  The solve is direct every epoch (no iterative or
    warm-started approximation): the consequents are the ridge least-squares optimum to the
    accuracy of a backward-stable Cholesky solve.
    """

    #: build the torch views that run this class's grid epoch (subclasses with their own
    #: kernels switch it off)
    _torch_plans = True

    def __init__(self, layer: ANFISLayer, X: torch.Tensor, Y: torch.Tensor, ridge: float):
        L = layer
        self.layer = layer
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
        self.XY = torch.from_numpy((Xn_ := np.ascontiguousarray(xtT.T))[:, :, None]
                                   * Yn[:, None, :]).reshape(B, n1 * n_out)
        del Xn_
        self.ptrs = self._ptrs(L)
        self.params = (L.centres, L.log_sigma, L.consequents)
        self.c = L.centres.detach().numpy()
        self.ls = L.log_sigma.detach().numpy()
        self.cons = L.consequents.detach().numpy()
        self.consT = self.cons.reshape(n_out, P).T  # [P, n_out] view: theta is written through it
        # consequents as [n_out, n1, R] and [R, n_out, n1] (copies, refreshed after every solve)
        self.cons_oir = np.empty((n_out, n1, R))
        self.cons_roi = np.empty((R, n_out, n1))
        self.sel = np.ascontiguousarray(L.selection.numpy())  # [n M, R]
        self.selT = np.ascontiguousarray(self.sel.T)  # [R, n M]
        # buffers
        self.z = np.empty((n, M, B))
        self.T = np.empty((n_out, n1, B))  # T[o, i, b] = sum_r cons[o, r, i] wbar[r, b]
        self.DX = np.empty((n_out, n1, B))  # DX[o, i, b] = dE/dy[o, b] xt[i, b]
        self.y = np.empty((n_out, B))
        self.err = np.empty((n_out, B))
        self.dy = np.empty((n_out, B))
        self.gbuf = np.empty((R, B))
        self.sbuf = np.empty(B)
        self.dlm = np.empty((n * M, B))
        self.dz = np.empty((n, M, B))
        self.grad = np.empty(2 * n * M)
        self.grad_c = self.grad[: n * M].reshape(n, M)
        self.grad_ls = self.grad[n * M :].reshape(n, M)
        self.G = np.empty((P, P))
        self.G_t = torch.from_numpy(self.G)
        self.Gdiag = self.G.reshape(-1)[:: P + 1]
        self.GF = self.G.T  # Fortran-ordered view of the same buffer
        self.b = np.empty((R, n1 * n_out))
        self.b_t = torch.from_numpy(self.b)
        mfs = [int(m) for m in L.n_mfs]
        self.grid = _is_full_grid(L)
        self.valid = False  # True while the cached forward state matches the parameters
        if self.grid:
            self._setup_grid(mfs)
        else:
            self.W = np.empty((R, B))
            self.wmin = np.empty(B)
            self.wsum = np.empty(B)
            self.Phi = np.empty((R, n1, B))
            self.Phi_t = torch.from_numpy(self.Phi.reshape(P, B))
        if self._torch_plans or not self.grid:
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

    def _setup_grid(self, mfs: list[int]) -> None:
        B, n, M, R, n1 = self.B, self.n, self.M, self.R, self.n1
        self.mfs = mfs
        self.pad = None
        if any(m < M for m in mfs):
            self.pad = np.where(self.layer.mf_valid.numpy(), 0.0, np.inf)[:, :, None]
        self.e = np.empty((n, M, B))
        self.emin = np.empty((n, B))
        self.esum = np.empty((n, B))
        plans = self._torch_plans
        if plans:
            # W = mubar_1 (x) ... (x) mubar_n (row-wise Kronecker products, in stages)
            self.w_plan, W = _kron_plan(self.e[0, : mfs[0]],
                                        [self.e[k, : mfs[k]] for k in range(1, n)])
            self.W = np.empty((mfs[0], B)) if n == 1 else W
        # unordered MF pairs (a <= a') per input, as rows of e.reshape(n M, B)
        pair_tab, ia, ja, npairs = [], [], [], []
        for k, m in enumerate(mfs):
            tab = np.full((M, M), -1, dtype=np.int64)
            cnt = 0
            for a in range(m):
                for a2 in range(a, m):
                    tab[a, a2] = tab[a2, a] = cnt
                    ia.append(k * M + a)
                    ja.append(k * M + a2)
                    cnt += 1
            pair_tab.append(tab)
            npairs.append(cnt)
        if plans:
            self.S = np.empty((len(ia), B))
            # S rows of input k, first MF a: mubar[k, a] * mubar[k, a:m_k] (contiguous rows)
            self.pair_plan, row = [], 0
            e_t, S_t = torch.from_numpy(self.e), torch.from_numpy(self.S)
            for k, m in enumerate(mfs):
                for a in range(m):
                    self.pair_plan.append((e_t[k, a][None, :], e_t[k, a:m],
                                           S_t[row : row + m - a]))
                    row += m - a
        self.pair_off = off = np.cumsum([0, *npairs])
        iq, jq = np.triu_indices(n1)
        nq = iq.size
        U = self.xtT[iq] * self.xtT[jq]  # [nq, B]
        # H[(p_1..p_n), q] = sum_b prod_k S_k[p_k, b] U[q, b] as one product of a left factor
        # (Kronecker product of the pair rows of inputs < split) and a right factor (those of
        # inputs >= split, times U); the split that materialises the fewest rows is used.
        rows = [math.prod(npairs[:s]) + math.prod(npairs[s:]) * nq for s in range(1, n + 1)]
        self.split = split = 1 + int(np.argmin(rows))
        self.U = U
        if plans:
            S = self.S
            self.left_plan, self.QL = _kron_plan(
                S[off[0] : off[1]], [S[off[k] : off[k + 1]] for k in range(1, split)])
            self.QL_t = torch.from_numpy(self.QL)
            if split == n:  # the right factor is U itself, a constant
                self.right_plan = []
                self.QR_t = torch.from_numpy(U)
            else:
                self.right_plan, right = _kron_plan(
                    S[off[split] : off[split + 1]],
                    [S[off[k] : off[k + 1]] for k in range(split + 1, n)] + [U])
                self.QR_t = torch.from_numpy(right)
        nQ = math.prod(npairs)
        qtab = np.empty((n1, n1), dtype=np.int64)
        qtab[iq, jq] = qtab[jq, iq] = np.arange(nq)
        rule_mf = self.layer.rule_mf.numpy()
        strides = np.cumprod([1, *npairs[::-1]])[:-1][::-1]  # C order over the inputs
        pidx = np.zeros((R, R), dtype=np.int64)
        for k in range(n):
            pidx += strides[k] * pair_tab[k][rule_mf[:, k][:, None], rule_mf[:, k][None, :]]
        idx = pidx[:, None, :, None] * nq + qtab[None, :, None, :]
        self.gidx_t = torch.from_numpy(np.ascontiguousarray(idx.reshape(-1)))
        if plans:
            self.H = np.empty(nQ * nq)  # C order over (p_1..p_n, q) = (left rows, right rows)
            self.H_t = torch.from_numpy(self.H).view(self.QL.shape[0], -1)

    # ------------------------------------------------------------------------------------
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

    @staticmethod
    def _reduce(a: np.ndarray, op, out: np.ndarray) -> np.ndarray:
        """Reduce ``a[:, j, :]`` over ``j`` with ``op`` into ``out`` (short middle axis)."""
        np.copyto(out, a[:, 0, :])
        for j in range(1, a.shape[1]):
            op(out, a[:, j, :], out=out)
        return out

    def forward(self) -> None:
        """z, memberships and normalised firing strengths ``W`` for the current premises."""
        self.inv_s = inv_s = np.exp(-self.ls)[:, :, None]
        z = np.subtract(self.XT, self.c[:, :, None], out=self.z)
        z *= inv_s
        if self.grid:
            e = np.multiply(z, z, out=self.e)  # -2 log mu
            if self.pad is not None:
                e += self.pad  # padded MF slots: mu = 0
            self._reduce(e, np.minimum, self.emin)
            np.subtract(e, self.emin[:, None, :], out=e)
            e *= -0.5
            np.exp(e, out=e)
            e /= self._reduce(e, np.add, self.esum)[:, None, :]  # per-input mubar [n, M, B]
            if self.n == 1:
                self.W[...] = e[0, : self.mfs[0]]
            for a, b, out in self.w_plan:
                torch.mul(a, b, out=out)
        else:
            q = self.selT @ (z * z).reshape(-1, self.B)  # -2 log w [R, B]
            W = self.W
            np.min(q, axis=0, out=self.wmin)
            np.subtract(self.wmin, q, out=W)
            W *= 0.5
            np.exp(W, out=W)
            W /= np.sum(W, axis=0, out=self.wsum)

    def gram(self) -> np.ndarray:
        """``Phi^T Phi`` into ``self.G`` (after :meth:`forward`)."""
        if self.grid:
            for a, b, out in self.pair_plan:
                torch.mul(a, b, out=out)
            for a, b, out in self.left_plan:
                torch.mul(a, b, out=out)
            for a, b, out in self.right_plan:
                torch.mul(a, b, out=out)
            torch.mm(self.QL_t, self.QR_t.T, out=self.H_t)
            torch.index_select(self.H_t.view(-1), 0, self.gidx_t, out=self.G_t.view(-1))
        else:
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
        ``T = cons[o, :, i] @ wbar`` (no ``[n_out, R, B]`` array)."""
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
        # g[r, b] = dE/dwbar = sum_{o, i} cons[o, r, i] dy[o, b] xt[i, b]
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
    """The row program of :func:`gearnet.models._kernels.grid_forward` for a full grid with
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


class _NumbaGridEpoch(_FastEpoch):
    """The epoch of :class:`_FastEpoch` on a grid rule base with the elementwise work fused into
    compiled passes over the samples (:mod:`gearnet.models._kernels`):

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
    depend on the thread count.  The solve is the same direct Cholesky solve as :class:`_FastEpoch`.
    """

    _torch_plans = False

    def __init__(self, layer: ANFISLayer, X: torch.Tensor, Y: torch.Tensor, ridge: float):
        super().__init__(layer, X, Y, ridge)
        if not self.grid:
            raise ValueError("rules: _NumbaGridEpoch needs a full grid rule base")
        n, M, R, B = self.n, self.M, self.R, self.B
        mfs = self.mfs
        self.mfs_a = np.asarray(mfs, dtype=np.int64)
        self.rule_mf = np.ascontiguousarray(self.layer.rule_mf.numpy(), dtype=np.int64)
        nq = self.U.shape[0]
        self.prog, (o_W, o_L, nL, o_R, nR, o_U) = _numba_program(
            tuple(mfs), M, nq, tuple(int(v) for v in self.pair_off), self.split)
        # block scratch of the row program (rows as in _numba_program, _BLOCK samples)
        self.S_blk = np.zeros((o_U + nq, _nbk._BLOCK))
        self.W = np.empty((R, B))
        self.W_t = torch.from_numpy(self.W)
        self.U = np.ascontiguousarray(self.U)
        self.fwd_rows = (o_W, o_L, nL, o_R, nR)
        self.o_U = o_U
        self.H = np.empty((nL, nR))
        self.H_t = torch.from_numpy(self.H)
        self.b = np.empty((R, self.n1 * self.n_out))
        self.b_t = torch.from_numpy(self.b)
        self.XYn = np.ascontiguousarray(self.XY.numpy())
        self.blas = (_nbk.DGEMM, np.zeros(8, dtype=_nbk.BLAS_INT),
                     np.frombuffer(b"TNN", dtype=np.uint8).copy(), np.array([1.0, 0.0]))
        self.oblas = (_nbk.DGEMM, np.zeros(8, dtype=_nbk.BLAS_INT),
                      np.frombuffer(b"TNN", dtype=np.uint8).copy(), np.array([1.0, 0.0]))
        self.lints = np.zeros(4, dtype=_nbk.LAPACK_INT)
        self.diag_factor = 1.0 + self.ridge
        self.lchar = np.frombuffer(b"L", dtype=np.uint8).copy()
        self.gidx = np.ascontiguousarray(self.gidx_t.numpy(), dtype=np.int64)
        iu, ju = np.triu_indices(self.P)
        self.gidx_up = np.ascontiguousarray(self.gidx.reshape(self.P, self.P)[iu, ju],
                                            dtype=np.int32)
        self.z = np.zeros((n, M, B))
        self.e = np.full((n, M, B), -np.inf)  # padded MF slots stay -inf: mubar = 0
        self.mu = np.zeros((n, M, B))
        self.inv_s2 = np.ones((n, M))
        self.no_theta = np.empty((0, self.n_out))
        self.XT2 = np.ascontiguousarray(self.XT[:, 0, :])
        self.grad = np.zeros(2 * n * M)
        self.grad_valid = False
        no, n1 = self.n_out, self.n1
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
    def forward(self) -> None:
        local = _nbk.MKL_SET_LOCAL_THREADS
        prev = local(1) if local is not None else None
        try:
            self._forward()
        finally:
            if local is not None:
                local(prev)

    def solve(self) -> float | None:
        local = _nbk.MKL_SET_LOCAL_THREADS
        prev = local(1) if local is not None else None
        try:
            return self._solve()
        finally:
            if local is not None:
                local(prev)

    def forward_solve(self) -> float | None:
        local = _nbk.MKL_SET_LOCAL_THREADS
        prev = local(1) if local is not None else None
        try:
            self._forward()
            return self._solve()
        finally:
            if local is not None:
                local(prev)

    def gram(self) -> np.ndarray:
        _nbk.assemble_gram(self.H, self.gidx, self.G, 1.0, 0.0, True)
        return self.G

    def outputs(self, refresh: bool = True) -> float:
        local = _nbk.MKL_SET_LOCAL_THREADS
        prev = local(1) if local is not None else None
        try:
            sse = _nbk.outputs_and_gradient(
                self.no_theta, self.cons, self.W, self.xtT, self.YT, self.z, self.inv_s2,
                self.rule_mf, self.mfs_a, self.y, self.err, self.grad, True, *self.work,
                *self.oblas)
        finally:
            if local is not None:
                local(prev)
        self.grad_valid = True
        return math.sqrt(sse / self.err.size)

    def gradient(self) -> np.ndarray:
        if not self.grad_valid:
            self.outputs()
        return self.grad


class HybridTrainer:
    """Full-batch hybrid learning (LSE consequents + one premise gradient step per epoch).

    Parameters
    ----------
    layer: the :class:`ANFISLayer` to train (its MFs should be initialised from data first).
    step_rule: ``"matlab"`` (normalised gradient, adaptive step) or ``"adam"``.
    step_size: MATLAB initial step size (0.01).
    lr: Adam learning rate (used when ``step_rule="adam"``).
    ridge: relative ridge of the least-squares step, ``lambda_j = ridge * (Phi^T Phi)_jj`` (a
        plain ridge on unit-norm regressor columns).  ``None`` (default) uses ``default_ridge``:
        the numerical 1e-10 refuses under-determined problems, a regularising default (the
        classifiers' 0.1) solves them; ``0`` solves with rank-revealing ``gelsd`` and also refuses
        them; a positive value is used as given and allows fewer samples than consequent
        parameters.
    keep_best: remember the state of lowest training RMSE (MATLAB returns that FIS).
    """

    #: use the NumPy epoch (:class:`_FastEpoch`) where it applies; the tests switch it off to
    #: compare against the torch implementation
    _fast_enabled = True
    #: run the grid epoch through the compiled kernels (:class:`_NumbaGridEpoch`) when numba is
    #: importable; the tests switch it off to compare against the NumPy epoch
    _numba_enabled = True

    def __init__(
        self,
        layer: ANFISLayer,
        step_rule: str = "matlab",
        step_size: float = 0.01,
        lr: float = 0.01,
        ridge: float | None = None,
        keep_best: bool = True,
        default_ridge: float = DEFAULT_RIDGE,
    ) -> None:
        if step_rule not in ("matlab", "adam"):
            raise ValueError(f"step_rule: got {step_rule!r}; expected 'matlab' or 'adam'")
        if not (step_size > 0):
            raise ValueError(f"step_size: got {step_size!r}; expected > 0")
        if not (lr > 0):
            raise ValueError(f"lr: got {lr!r}; expected > 0")
        if ridge is not None and not (ridge >= 0 and math.isfinite(ridge)):
            raise ValueError(f"ridge: got {ridge!r}; expected None or a finite value >= 0")
        self.layer = layer
        self.step_rule = step_rule
        self.ridge = ridge
        self.default_ridge = float(default_ridge)
        self.keep_best = keep_best
        self.rule = MatlabStepSize(step=step_size)
        self.lr = float(lr)
        self._adam_m: torch.Tensor | None = None
        self._adam_v: torch.Tensor | None = None
        self._adam_t = 0
        self.history: list[float] = []
        self.step_sizes: list[float] = []
        self.best_rmse = math.inf
        self.best_state: dict[str, torch.Tensor] | None = None
        self._cache: tuple | None = None
        self._xt = _OneSlot(None, None)
        self._ws: _FastEpoch | None = None
        self._ws_versions: tuple = ()
        self._upd: np.ndarray | None = None
        self._adam_views: tuple | None = None
        self.lstsq_driver_used = ""

    # --------------------------------------------------------------------------------------
    def _effective_ridge(self) -> float:
        return self.default_ridge if self.ridge is None else float(self.ridge)

    def _regularised(self) -> bool:
        """The least-squares step is a ridge problem, well posed for any sample count: an explicit
        ``ridge > 0``, or ``ridge=None`` with a regularising default (the classifiers' 0.1), not
        the numerical 1e-10 jitter of :data:`DEFAULT_RIDGE`."""
        if self.ridge is not None:
            return self.ridge > 0
        return self.default_ridge > DEFAULT_RIDGE

    def _check_determined(self, n: int, p: int) -> None:
        if n < p and not self._regularised():
            raise ValueError(
                f"least squares is under-determined: {n} training samples for {p} consequent "
                f"parameters per output ({self.layer.n_rules} rules x {self.layer.n_inputs + 1}); "
                f"pass ridge > 0 (e.g. ridge=1e-3) or use fewer rules (fewer MFs, or "
                f"rules='cluster' with a smaller n_rules)"
            )

    def _versions(self) -> tuple:
        p = self.layer._parameters
        return (p["centres"]._version, p["log_sigma"]._version, p["consequents"]._version)

    def _fast_for(self, X: torch.Tensor, Y: torch.Tensor) -> _FastEpoch | None:
        """The NumPy workspace for ``(X, Y)``, or None where the torch path is needed (not
        float64 on the CPU, or ridge 0, which is solved rank-revealing)."""
        if not self._fast_enabled:
            return None
        L = self.layer
        ws = self._ws
        if (ws is not None and X is ws.X_src and Y is ws.Y_src and X._version == ws.X_ver
                and Y._version == ws.Y_ver and ws.same_params(L)):
            return ws  # the common case: the same tensors every epoch
        f64 = torch.float64
        if not (X.dtype == f64 and Y.dtype == f64 and L.centres.dtype == f64
                and L.consequents.dtype == f64 and X.device.type == "cpu"
                and Y.device.type == "cpu" and L.centres.device.type == "cpu"
                and X.ndim == 2 and Y.ndim == 2 and Y.shape[1] == L.n_outputs
                and X.shape[1] == L.n_inputs and X.shape[0] == Y.shape[0]):
            return None
        if not self._effective_ridge() > 0:
            return None
        if ws is not None and ws.matches(L, X, Y):
            ws.X_src, ws.X_ver, ws.Y_src, ws.Y_ver = X, X._version, Y, Y._version
            return ws
        self._ws = ws = self._new_workspace(L, X.detach(), Y.detach())
        ws.valid = False
        return ws

    def _new_workspace(self, L: ANFISLayer, X: torch.Tensor, Y: torch.Tensor) -> _FastEpoch:
        if self._numba_enabled and _nbk is not None and _is_full_grid(L):
            return _NumbaGridEpoch(L, X, Y, self._effective_ridge())
        return _FastEpoch(L, X, Y, self._effective_ridge())

    def _fast_solve(self, ws: _FastEpoch, X: torch.Tensor, Y: torch.Tensor) -> float:
        self._check_determined(ws.B, ws.P)
        rmse = ws.forward_solve()
        if rmse is None:  # Cholesky failed or gave a non-finite fit: the rank-revealing path
            with torch.no_grad():
                rmse = self._solve_consequents(X, Y)
            ws.valid = False
        else:
            self.lstsq_driver_used = "cholesky"
        self._ws_versions = self._versions()
        return rmse

    def _fast_gradient(self, ws: _FastEpoch) -> np.ndarray:
        if not (ws.valid and self._ws_versions == self._versions()):
            ws.forward()  # premises or consequents were changed from outside since the solve
            ws.outputs()
            ws.valid = True
            self._ws_versions = self._versions()
        return ws.gradient()

    def _fast_update(self, ws: _FastEpoch, g: np.ndarray) -> None:
        """Premise step from the flat gradient ``g`` (NumPy, in place on the parameters)."""
        if isinstance(ws, _NumbaGridEpoch):
            if self.step_rule == "matlab":
                _nbk.premise_update_normalised(ws.c, ws.ls, g, self.rule.step)
            else:
                m, v = self._adam_np(g)
                self._adam_t += 1
                t = self._adam_t
                _nbk.premise_update_adam(ws.c, ws.ls, g, m, v, self.lr, 0.9, 0.999, 1e-8,
                                         1.0 - 0.9**t, 1.0 - 0.999**t)
            ws.valid = False
            return
        if self._upd is None or self._upd.shape != g.shape:
            self._upd = np.empty_like(g)
        upd = self._upd
        if self.step_rule == "matlab":
            norm = math.sqrt(float(np.dot(g, g)))
            if not (norm > 0 and math.isfinite(norm)):
                return
            np.multiply(g, self.rule.step / norm, out=upd)
        else:
            b1, b2, eps = 0.9, 0.999, 1e-8
            if self._adam_m is None or self._adam_m.device.type != "cpu":
                self._adam_m = torch.zeros(g.shape, dtype=torch.float64)
                self._adam_v = torch.zeros(g.shape, dtype=torch.float64)
            self._adam_t += 1
            t = self._adam_t
            m, v = self._adam_m.numpy(), self._adam_v.numpy()
            m *= b1
            m += np.multiply(g, 1.0 - b1, out=upd)
            v *= b2
            np.multiply(g, g, out=upd)
            upd *= 1.0 - b2
            v += upd
            np.multiply(v, 1.0 / (1.0 - b2**t), out=upd)
            np.sqrt(upd, out=upd)
            upd += eps
            np.divide(m, upd, out=upd)
            upd *= self.lr / (1.0 - b1**t)
        k = ws.c.size
        ws.c.reshape(-1)[:] -= upd[:k]
        ws.ls.reshape(-1)[:] -= upd[k:]
        ws.valid = False

    def _adam_np(self, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """NumPy views of the Adam moments (CPU float64 tensors, created on first use)."""
        if self._adam_m is None or self._adam_m.device.type != "cpu":
            self._adam_m = torch.zeros(g.shape, dtype=torch.float64)
            self._adam_v = torch.zeros(g.shape, dtype=torch.float64)
            self._adam_views = None
        if self._adam_views is None or self._adam_views[0] is not self._adam_m:
            self._adam_views = (self._adam_m, self._adam_m.numpy(), self._adam_v.numpy())
        return self._adam_views[1], self._adam_views[2]

    # --------------------------------------------------------------------------------------
    def _parts(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """z [B, n, M], wbar [B, R], xt [B, n+1] for the current premises (no graph)."""
        L = self.layer
        inv_s = torch.exp(-L.log_sigma.detach())
        z = (x.unsqueeze(-1) - L.centres.detach()).mul_(inv_s)
        logw = (z * z).reshape(x.shape[0], -1) @ L.selection  # = -2 log w
        # softmax of -logw/2 written out (torch.softmax is slow on [B, R] float64 with small R)
        e = torch.exp((logw.amin(dim=1, keepdim=True) - logw).mul_(0.5))
        wbar = e.div_(e.sum(dim=1, keepdim=True))
        xt = self._xt.get(x)
        if xt is None:
            xt = torch.cat([x, torch.ones_like(x[:, :1])], dim=1)
            self._xt = _OneSlot(x, xt)
        return z, wbar, xt

    def _solve(self, phi: torch.Tensor, Y: torch.Tensor) -> torch.Tensor:
        n, p = phi.shape
        ridge = self._effective_ridge()
        self._check_determined(n, p)
        if ridge > 0 and phi.dtype == torch.float64 and phi.device.type == "cpu":
            # Normal equations G = Phi^T Phi by BLAS syrk (half the flops of a matmul; Phi^T is
            # Fortran-ordered, so no copy), Jacobi-scaled ridge lambda_j = ridge * G_jj (a plain
            # ridge on unit-norm columns, so weakly firing rules are not swamped), then LAPACK
            # dposv (Cholesky factor + solve in one call).
            G = _dsyrk(1.0, phi.numpy().T, trans=0, lower=0)
            d = G.ravel(order="F")[:: p + 1]  # a view: G is Fortran-ordered
            if not np.shares_memory(d, G):  # pragma: no cover - defensive
                raise RuntimeError("internal error: diagonal view of G is a copy")
            d *= 1.0 + ridge
            d += 1e-300  # a rule that never fires: zero column, zero pivot
            rhs = (phi.T @ Y).numpy()
            _, theta, info = _dposv(G, rhs, lower=0, overwrite_a=1)
            if info == 0:
                self.lstsq_driver_used = "cholesky"
                return torch.from_numpy(theta)
        elif ridge > 0:
            G = phi.T @ phi
            G.diagonal().mul_(1.0 + ridge).add_(1e-300)
            Lc, info = torch.linalg.cholesky_ex(G)
            if int(info) == 0:
                self.lstsq_driver_used = "cholesky"
                return torch.cholesky_solve(phi.T @ Y, Lc)
        if ridge > 0:
            # Cholesky failed: augmented system [Phi; diag(sqrt(lambda))] theta = [Y; 0],
            # solved rank-revealing
            lam = ridge * (phi * phi).sum(0)
            aug = torch.cat([phi, torch.diag(torch.sqrt(lam))], dim=0)
            rhs = torch.cat([Y, torch.zeros(p, Y.shape[1], dtype=Y.dtype)], dim=0)
            self.lstsq_driver_used = "gelsd"
            return torch.linalg.lstsq(aug, rhs, driver="gelsd").solution
        self.lstsq_driver_used = "gelsd"
        return torch.linalg.lstsq(phi, Y, driver="gelsd").solution

    def solve_consequents(self, X: torch.Tensor, Y: torch.Tensor) -> float:
        """Least-squares consequents for fixed premises; returns the training RMSE."""
        with torch.no_grad():
            ws = self._fast_for(X, Y)
            if ws is not None:
                return self._fast_solve(ws, X, Y)
            return self._solve_consequents(X, Y)

    def _solve_consequents(self, X: torch.Tensor, Y: torch.Tensor) -> float:
        L = self.layer
        z, wbar, xt = self._parts(X)
        B = X.shape[0]
        phi = (wbar.unsqueeze(-1) * xt.unsqueeze(1)).reshape(B, -1)
        theta = self._solve(phi, Y)  # [P, O]
        y = phi @ theta
        err = y - Y
        rmse = float(torch.sqrt((err * err).mean()))
        if not math.isfinite(rmse) and self.lstsq_driver_used == "cholesky":
            # Cholesky succeeded on a numerically singular system: redo it rank-revealing
            theta = torch.linalg.lstsq(phi, Y, driver="gelsd").solution
            self.lstsq_driver_used = "gelsd"
            y = phi @ theta
            err = y - Y
            rmse = float(torch.sqrt((err * err).mean()))
        L.consequents.copy_(theta.T.reshape(L.n_outputs, L.n_rules, L.n_inputs + 1))
        self._cache = (X, Y, z, wbar, xt, y, err)
        return rmse

    def premise_gradient(
        self, X: torch.Tensor, Y: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """d MSE / d centres and d MSE / d log_sigma at the current state (closed form)."""
        with torch.no_grad():
            ws = self._fast_for(X, Y)
            if ws is not None:
                g = self._fast_gradient(ws).copy()
                k = ws.c.size
                return (torch.from_numpy(g[:k].reshape(ws.c.shape)),
                        torch.from_numpy(g[k:].reshape(ws.ls.shape)))
            return self._premise_gradient(X, Y)

    def _premise_gradient(self, X, Y):
        L = self.layer
        c = self._cache
        if c is not None and c[0] is X and c[1] is Y:
            _, _, z, wbar, xt, y, err = c
        else:
            z, wbar, xt = self._parts(X)
            y = L.forward(X)
            err = y - Y
        B, n_out = err.shape
        dy = err * (2.0 / (B * n_out))  # dE/dy
        # f[b, o, r] = consequents[o, r] . xt[b];  g[b, r] = sum_o dy[b, o] f[b, o, r]
        f = (xt @ L.consequents.detach().reshape(-1, L.n_inputs + 1).T).reshape(B, n_out, L.n_rules)
        g = f[:, 0, :] * dy[:, :1] if n_out == 1 else (f * dy.unsqueeze(-1)).sum(1)
        dlogw = wbar * (g - (dy * y).sum(1, keepdim=True))
        dlogmu = (dlogw @ L.selection.T).reshape(z.shape)  # [B, n, M]
        inv_s = torch.exp(-L.log_sigma.detach())
        dz = dlogmu * z  # d/dz of -0.5 z^2 is -z; with dz/dc = -1/s -> dlogmu * z / s
        grad_c = dz.sum(0) * inv_s
        grad_ls = (dz * z).sum(0)
        return grad_c, grad_ls

    def _premise_step(self, X: torch.Tensor, Y: torch.Tensor) -> None:
        L = self.layer
        grad_c, grad_ls = self._premise_gradient(X, Y)
        g = torch.cat([grad_c.reshape(-1), grad_ls.reshape(-1)])
        if self.step_rule == "matlab":
            norm = float(torch.linalg.vector_norm(g))
            if not (norm > 0 and math.isfinite(norm)):
                self._cache = None
                return
            upd = g.mul_(self.rule.step / norm)
        else:
            upd = self._adam(g)
        k = grad_c.numel()
        L.centres.data.sub_(upd[:k].view_as(grad_c))
        L.log_sigma.data.sub_(upd[k:].view_as(grad_ls))
        self._cache = None

    def _adam(self, g: torch.Tensor) -> torch.Tensor:
        """Adam (Kingma & Ba; torch.optim.Adam defaults betas (0.9, 0.999), eps 1e-8)."""
        b1, b2, eps = 0.9, 0.999, 1e-8
        if self._adam_m is None:
            self._adam_m = torch.zeros_like(g)
            self._adam_v = torch.zeros_like(g)
        self._adam_t += 1
        t = self._adam_t
        self._adam_m.lerp_(g, 1.0 - b1)
        self._adam_v.mul_(b2).addcmul_(g, g, value=1.0 - b2)
        denom = (self._adam_v / (1.0 - b2**t)).sqrt_().add_(eps)
        return (self._adam_m * (self.lr / (1.0 - b1**t))).div_(denom)

    def step(self, X: torch.Tensor, Y: torch.Tensor) -> float:
        """One hybrid epoch on the full batch ``X`` [B, n], ``Y`` [B, n_outputs] (float64).

        Returns the training RMSE after the least-squares step.
        """
        # the NumPy / compiled epoch runs no torch operation (it writes the parameters'
        # storage through NumPy views), so it needs no torch.no_grad context
        ws = self._fast_for(X, Y)
        if ws is not None:
            if self.history:
                self._fast_update(ws, self._fast_gradient(ws))
            rmse = self._fast_solve(ws, X, Y)
        else:
            with torch.no_grad():
                if self.history:
                    self._premise_step(X, Y)
                rmse = self._solve_consequents(X, Y)
        self.history.append(rmse)
        self.step_sizes.append(self.rule.step if self.step_rule == "matlab" else self.lr)
        if self.step_rule == "matlab":
            self.rule.update(rmse)
        if self.keep_best and rmse < self.best_rmse:
            self.best_rmse = rmse
            L = self.layer
            if self.best_state is None:
                self.best_state = {
                    "centres": L.centres.detach().clone(),
                    "log_sigma": L.log_sigma.detach().clone(),
                    "consequents": L.consequents.detach().clone(),
                }
                self._best_np = (
                    [t.numpy() for t in self.best_state.values()]
                    if all(t.device.type == "cpu" for t in self.best_state.values()) else None
                )
            elif ws is not None and self._best_np is not None:
                np.copyto(self._best_np[0], ws.c)
                np.copyto(self._best_np[1], ws.ls)
                np.copyto(self._best_np[2], ws.cons)
            else:
                self.best_state["centres"].copy_(L.centres.detach())
                self.best_state["log_sigma"].copy_(L.log_sigma.detach())
                self.best_state["consequents"].copy_(L.consequents.detach())
        return rmse

    @torch.no_grad()
    def restore_best(self) -> None:
        """Load the lowest-training-error state seen (no-op without ``keep_best``)."""
        if self.best_state is None:
            return
        L = self.layer
        L.centres.copy_(self.best_state["centres"])
        L.log_sigma.copy_(self.best_state["log_sigma"])
        L.consequents.copy_(self.best_state["consequents"])
        self._cache = None

    def fit(self, X: torch.Tensor, Y: torch.Tensor, epochs: int) -> list[float]:
        """Run ``epochs`` hybrid steps (then restore the best state); returns the RMSE history."""
        _check_finite("X", X)
        _check_finite("Y", Y)
        for _ in range(int(epochs)):
            self.step(X, Y)
        if self.keep_best:
            self.restore_best()
        return self.history


# ------------------------------------------------------------------------------------------
def gradient_loss(layer: ANFISLayer, x: torch.Tensor, target: torch.Tensor, objective: str):
    """Objective of pure-gradient training.

    ``"mse"``: mean squared error against float targets [B, O] (regression / class codes).
    ``"cross_entropy"``: the outputs are logits, ``target`` holds class indices [B].
    Returns ``(loss, outputs)``.
    """
    out = layer(x)
    if objective == "mse":
        return F.mse_loss(out, target.to(out.dtype)), out
    if objective == "cross_entropy":
        return F.cross_entropy(out, target.long()), out
    raise ValueError(f"objective: got {objective!r}; expected 'mse' or 'cross_entropy'")


class GradientTrainer:
    """Mini-batch Adam on every parameter (premises and consequents)."""

    def __init__(
        self,
        layer: ANFISLayer,
        objective: str = "mse",
        lr: float = 0.01,
        batch_size: int | None = 32,
        seed: int | None = 0,
    ) -> None:
        if objective not in ("mse", "cross_entropy"):
            raise ValueError(f"objective: got {objective!r}; expected 'mse' or 'cross_entropy'")
        if batch_size is not None and int(batch_size) < 1:
            raise ValueError(f"batch_size: got {batch_size!r}; expected None or >= 1")
        self.layer = layer
        self.objective = objective
        self.batch_size = batch_size
        self.optimizer = torch.optim.Adam(layer.parameters(), lr=lr)
        self.generator = torch.Generator().manual_seed(0 if seed is None else int(seed))
        self.history: list[float] = []

    def epoch(self, X: torch.Tensor, T: torch.Tensor) -> float:
        n = X.shape[0]
        bs = n if self.batch_size is None else min(int(self.batch_size), n)
        order = torch.randperm(n, generator=self.generator)
        total = 0.0
        for start in range(0, n, bs):
            idx = order[start : start + bs]
            self.optimizer.zero_grad(set_to_none=True)
            loss, _ = gradient_loss(self.layer, X[idx], T[idx], self.objective)
            loss.backward()
            self.optimizer.step()
            total += float(loss.detach()) * idx.numel()
        self.history.append(total / n)
        return self.history[-1]

    def fit(self, X: torch.Tensor, T: torch.Tensor, epochs: int) -> list[float]:
        _check_finite("X", X)
        for _ in range(int(epochs)):
            self.epoch(X, T)
        return self.history
