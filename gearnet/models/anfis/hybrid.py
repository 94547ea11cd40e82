"""Training of :class:`~gearnet.models.anfis.layer.ANFISLayer`: Jang's hybrid learning and pure gradient.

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
checks it against autograd.  The torch code of :class:`HybridTrainer` is the reference
implementation.  For float64 CPU tensors with ``ridge > 0`` the trainer runs the same epoch on
the fast path of :mod:`gearnet.models.anfis.hybrid_fast` instead: compiled numba kernels
(:class:`~gearnet.models.anfis.hybrid_fast.NumbaGridEpoch`) for full grid rule bases when numba
imports, else the NumPy/LAPACK workspace (:class:`~gearnet.models.anfis.hybrid_fast.FastEpoch`,
``Phi`` and its Gram matrix formed by one product).  Other dtypes, devices and ``ridge=0`` use
the torch implementation.  ``tests/test_anfis_fast.py`` checks each fast path against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from scipy.linalg.blas import dsyrk as _dsyrk
from scipy.linalg.lapack import dposv as _dposv

from gearnet.models.anfis.hybrid_fast import FastEpoch, NumbaGridEpoch, _is_full_grid, _nbk
from gearnet.models.anfis.layer import ANFISLayer

__all__ = ["DEFAULT_RIDGE", "numba_kernels", "MatlabStepSize", "HybridTrainer", "gradient_loss", "GradientTrainer"]

#: the compiled kernels of the grid epoch (the module :mod:`gearnet.models.anfis._kernels`), None
#: where numba does not import.  :class:`HybridTrainer` builds the numba workspace for a full grid
#: rule base only while this is not None: set it to None (tests, benchmarks) for the NumPy one.
numba_kernels = _nbk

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

    #: use the fast path (:mod:`gearnet.models.anfis.hybrid_fast`) where it applies; the tests switch
    #: it off to run the torch reference
    _fast_enabled = True
    #: run full grid rule bases through the compiled kernels (:class:`NumbaGridEpoch`) when numba
    #: is importable; switched off, they run the general NumPy workspace (:class:`FastEpoch`)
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
        self._ws: FastEpoch | None = None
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

    def _fast_for(self, X: torch.Tensor, Y: torch.Tensor) -> FastEpoch | None:
        """The fast workspace for ``(X, Y)``, or None where the torch path is needed (not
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

    def _new_workspace(self, L: ANFISLayer, X: torch.Tensor, Y: torch.Tensor) -> FastEpoch:
        if self._numba_enabled and numba_kernels is not None and _is_full_grid(L):
            return NumbaGridEpoch(L, X, Y, self._effective_ridge())
        return FastEpoch(L, X, Y, self._effective_ridge())

    def _fast_solve(self, ws: FastEpoch, X: torch.Tensor, Y: torch.Tensor) -> float:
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

    def _fast_gradient(self, ws: FastEpoch) -> np.ndarray:
        if not (ws.valid and self._ws_versions == self._versions()):
            ws.forward()  # premises or consequents were changed from outside since the solve
            ws.outputs()
            ws.valid = True
            self._ws_versions = self._versions()
        return ws.gradient()

    def _fast_update(self, ws: FastEpoch, g: np.ndarray) -> None:
        """Premise step from the flat gradient ``g`` (NumPy, in place on the parameters)."""
        if isinstance(ws, NumbaGridEpoch):
            if self.step_rule == "matlab":
                ws.premise_update_normalised(g, self.rule.step)
            else:
                m, v = self._adam_np(g)
                self._adam_t += 1
                ws.premise_update_adam(g, m, v, self.lr, self._adam_t)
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
        """One pass over ``X [B, n_inputs]`` in shuffled mini-batches, one Adam step each.

        Parameters
        ----------
        X : torch.Tensor
            Inputs ``[B, n_inputs]``.
        T : torch.Tensor
            Targets: ``[B, n_outputs]`` floats (``mse``) or ``[B]`` class indices
            (``cross_entropy``).

        Returns
        -------
        float
            The epoch's loss, the mean over samples of the mini-batch losses (also appended to
            ``history``).
        """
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
        """Run ``epochs`` calls of :meth:`epoch` (``X``, ``T`` as there).

        Returns
        -------
        list of float
            ``history``: the loss of every epoch so far.

        Raises
        ------
        ValueError
            ``X`` holds NaN or inf.
        """
        _check_finite("X", X)
        for _ in range(int(epochs)):
            self.epoch(X, T)
        return self.history
