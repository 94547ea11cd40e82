"""The fast path of HybridTrainer (gearnet.models.anfis.hybrid_fast): the NumPy workspace (FastEpoch,
any rule base) and the compiled grid epoch (NumbaGridEpoch), each against direct references: the
Gram matrix of the explicit design matrix, rank-revealing least squares (gelsd) after every
epoch, autograd for the premise gradient, and the torch implementation of HybridTrainer."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gearnet.models import ANFISLayer, HybridTrainer
from gearnet.models.anfis import hybrid
from gearnet.models.anfis.hybrid_fast import FastEpoch, NumbaGridEpoch


def _layer(n_inputs, n_outputs, seed, jitter=0.2, **kw):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(150, n_inputs))
    layer = ANFISLayer(n_inputs, n_outputs, **kw).init_from_data(X)
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        layer.centres.add_(jitter * torch.randn(layer.centres.shape, generator=g,
                                                dtype=torch.float64))
        layer.log_sigma.add_(jitter * torch.randn(layer.log_sigma.shape, generator=g,
                                                  dtype=torch.float64))
    Y = np.column_stack([np.sin(X.sum(1) + k) for k in range(n_outputs)])
    return layer, torch.tensor(X), torch.tensor(Y)


STRUCTURES = [
    dict(n_inputs=1, n_mfs=3),
    dict(n_inputs=2, n_mfs=4),
    dict(n_inputs=3, n_mfs=[2, 3, 2]),  # unequal MF counts: padded MF table
    dict(n_inputs=4, n_mfs=2),
    dict(n_inputs=5, n_mfs=[2, 1, 3, 2, 2]),
    dict(n_inputs=3, rules="cluster", n_rules=5),
]


@pytest.mark.parametrize("numba", [True, False])
@pytest.mark.parametrize("kw", STRUCTURES)
def test_gram_matches_explicit_design_matrix(kw, numba, monkeypatch):
    """The Kronecker-factored Gram matrix (numba, grids) and the formed one (NumPy, any rule
    base) equal Phi^T Phi of ANFISLayer.design_matrix, and the firing strengths equal
    layer.firing."""
    kw = dict(kw)
    monkeypatch.setattr(HybridTrainer, "_numba_enabled", numba)
    layer, X, Y = _layer(kw.pop("n_inputs"), 2, seed=1, **kw)
    tr = HybridTrainer(layer)
    ws = tr._fast_for(X, Y)
    kron = numba and hybrid.numba_kernels is not None and layer.rules == "grid"
    assert type(ws) is (NumbaGridEpoch if kron else FastEpoch)
    assert ws.grid == kron
    ws.forward()
    G = ws.gram().copy()
    phi = layer.design_matrix(X).detach().numpy()
    ref = phi.T @ phi
    np.testing.assert_allclose(G, ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    np.testing.assert_allclose(ws.W.T, layer.firing(X).detach().numpy(), rtol=0, atol=1e-15)


def _ridge_lstsq_reference(layer, X, Y, ridge):
    """argmin ||Phi theta - Y||^2 + sum_j lambda_j theta_j^2, lambda_j = ridge ||Phi_j||^2, by
    gelsd on the augmented system [Phi; diag(sqrt(lambda))]."""
    phi = layer.design_matrix(X).detach()
    lam = ridge * (phi * phi).sum(0)
    aug = torch.cat([phi, torch.diag(torch.sqrt(lam))], dim=0)
    rhs = torch.cat([Y, torch.zeros(phi.shape[1], Y.shape[1], dtype=Y.dtype)], dim=0)
    theta = torch.linalg.lstsq(aug, rhs, driver="gelsd").solution
    return phi, theta


@pytest.mark.parametrize("kw,ridge,rule", [
    (dict(n_inputs=2, n_mfs=4), 1e-10, "adam"),  # sinc-like regression, numerical ridge only
    (dict(n_inputs=3, n_mfs=3), 0.1, "adam"),  # classifier ridge, 2 outputs
    (dict(n_inputs=3, n_mfs=[2, 3, 2]), 1e-6, "matlab"),
    (dict(n_inputs=3, rules="cluster", n_rules=6), 1e-3, "adam"),
])
def test_consequents_after_every_epoch_are_the_least_squares_optimum(kw, ridge, rule):
    kw = dict(kw)
    layer, X, Y = _layer(kw.pop("n_inputs"), 2, seed=2, **kw)
    tr = HybridTrainer(layer, step_rule=rule, lr=0.1, ridge=ridge)
    for _ in range(12):
        rmse = tr.step(X, Y)
        assert tr.lstsq_driver_used == "cholesky"
        phi, theta_ref = _ridge_lstsq_reference(layer, X, Y, ridge)
        theta = layer.consequents.detach().reshape(layer.n_outputs, -1).T
        with torch.no_grad():
            lam = ridge * (phi * phi).sum(0)
            b = phi.T @ Y
            # the normal equations (Phi^T Phi + diag(lambda)) theta = Phi^T Y hold to 1e-12
            # relative (the documented tolerance; gelsd's own solution reaches ~1e-14 here)
            res = phi.T @ (phi @ theta) + lam[:, None] * theta - b
            assert float(res.norm() / b.norm()) <= 1e-12

            # the ridge objective is gelsd's minimum to 1e-10 relative ...
            j, j_ref = (float(((phi @ t - Y) ** 2).sum() + (lam[:, None] * t * t).sum())
                        for t in (theta, theta_ref))
            assert j <= j_ref * (1 + 1e-10)
            # ... and so are the fitted outputs (1e-8: the sinc-like case is ill-conditioned,
            # where both solutions sit within rounding of the optimum)
            y, y_ref = phi @ theta, phi @ theta_ref
            assert float((y - y_ref).abs().max()) <= 1e-8 * float(Y.abs().max())
        # the recorded RMSE is the RMSE of the layer's outputs
        with torch.no_grad():
            direct = float(torch.sqrt(((layer(X) - Y) ** 2).mean()))
        assert rmse == pytest.approx(direct, rel=1e-10)


@pytest.mark.parametrize("rule", ["adam", "matlab"])
@pytest.mark.parametrize("kw", STRUCTURES)
def test_numpy_epoch_follows_the_torch_implementation(kw, rule, monkeypatch):
    """The NumPy workspace (grids with numba switched off, and clusters) gives the training
    trajectory of the torch implementation."""
    kw = dict(kw)
    n = kw.pop("n_inputs")
    monkeypatch.setattr(HybridTrainer, "_numba_enabled", False)
    runs = []
    for fast in (True, False):
        monkeypatch.setattr(HybridTrainer, "_fast_enabled", fast)
        layer, X, Y = _layer(n, 2, seed=3, **kw)
        tr = HybridTrainer(layer, step_rule=rule, lr=0.05, ridge=1e-4)
        tr.fit(X, Y, 25)
        runs.append((np.array(tr.history), layer.centres.detach().clone(),
                     layer.log_sigma.detach().clone(), tr._ws))
    (h_fast, c_fast, s_fast, ws_fast), (h_torch, c_torch, s_torch, ws_torch) = runs
    assert type(ws_fast) is FastEpoch and ws_torch is None
    np.testing.assert_allclose(h_fast, h_torch, rtol=1e-8)
    np.testing.assert_allclose(c_fast.numpy(), c_torch.numpy(), rtol=0, atol=1e-8)
    np.testing.assert_allclose(s_fast.numpy(), s_torch.numpy(), rtol=0, atol=1e-8)


def _autograd_premise_gradient(layer, X, Y):
    layer.zero_grad()
    ((layer(X) - Y) ** 2).mean().backward()
    return layer.centres.grad.numpy().copy(), layer.log_sigma.grad.numpy().copy()


def test_premise_gradient_after_outside_changes_and_cluster_rules():
    """The cached forward state is dropped when the parameters change outside the trainer
    (restore_best, load_state_dict), and the gradient of a clustered rule base matches
    autograd too."""
    for kw in (dict(n_mfs=3), dict(rules="cluster", n_rules=5)):
        layer, X, Y = _layer(3, 2, seed=4, **kw)
        tr = HybridTrainer(layer, step_rule="adam", lr=0.1, ridge=1e-3)
        for _ in range(5):
            tr.step(X, Y)
        state = {k: v.clone() for k, v in layer.state_dict().items()}
        for _ in range(3):
            tr.step(X, Y)
        layer.load_state_dict(state)  # back to epoch 5, behind the trainer's back
        gc, gl = tr.premise_gradient(X, Y)
        rc, rl = _autograd_premise_gradient(layer, X, Y)
        np.testing.assert_allclose(gc.numpy(), rc, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(gl.numpy(), rl, rtol=1e-9, atol=1e-13)
        tr.restore_best()
        gc, gl = tr.premise_gradient(X, Y)
        rc, rl = _autograd_premise_gradient(layer, X, Y)
        np.testing.assert_allclose(gc.numpy(), rc, rtol=1e-9, atol=1e-13)


def test_workspace_reuse_by_value_and_rebuild_on_new_data():
    layer, X, Y = _layer(2, 1, seed=5, n_mfs=3)
    tr = HybridTrainer(layer, step_rule="adam", lr=0.1)
    tr.step(X, Y)
    ws = tr._ws
    tr.step(X.clone(), Y.clone())  # a new tensor with the same values (Lightning's collation)
    assert tr._ws is ws
    X2 = X.clone()
    X2[0, 0] += 1.0
    tr.step(X2, Y)
    assert tr._ws is not ws
    phi, theta_ref = _ridge_lstsq_reference(layer, X2, Y, 1e-10)
    theta = layer.consequents.detach().reshape(1, -1).T
    assert float((phi @ theta - phi @ theta_ref).abs().max()) <= 1e-9
    X.add_(0.5)  # in place: the version counter changes, the workspace must not be reused
    tr.step(X, Y)
    assert not np.array_equal(tr._ws.Xc, X2.numpy())
    np.testing.assert_array_equal(tr._ws.Xc, X.numpy())


def test_float32_and_ridge_zero_use_the_torch_path():
    layer, X, Y = _layer(2, 1, seed=6, n_mfs=2)
    assert HybridTrainer(layer, ridge=0.0)._fast_for(X, Y) is None
    layer32 = ANFISLayer(2, 1, n_mfs=2, dtype=torch.float32).init_from_data(X.numpy())
    tr = HybridTrainer(layer32)
    assert tr._fast_for(X.float(), Y.float()) is None
    assert np.isfinite(tr.step(X.float(), Y.float()))


# --- the compiled (numba) grid epoch -------------------------------------------------------
GRIDS = [s for s in STRUCTURES if s.get("rules", "grid") == "grid"]


def _fit_path(kw, rule, impl, monkeypatch, epochs=25, n_out=2, ridge=1e-4):
    """A fit on ``impl``: "numba" (compiled grid epoch) or "torch" (the reference)."""
    kw = dict(kw)
    monkeypatch.setattr(HybridTrainer, "_fast_enabled", impl != "torch")
    layer, X, Y = _layer(kw.pop("n_inputs"), n_out, seed=7, **kw)
    tr = HybridTrainer(layer, step_rule=rule, lr=0.05, ridge=ridge)
    tr.fit(X, Y, epochs)
    assert (type(tr._ws) is NumbaGridEpoch) if impl == "numba" else (tr._ws is None)
    return tr, layer


def _assert_same_fit(tr_a, l_a, tr_b, l_b):
    """Same training trajectory: RMSE per epoch, premises and fitted outputs (the consequents
    of a weakly firing rule are themselves ill-determined, so they are compared through the
    outputs)."""
    np.testing.assert_allclose(tr_a.history, tr_b.history, rtol=1e-8)
    for name in ("centres", "log_sigma"):
        np.testing.assert_allclose(getattr(l_a, name).detach().numpy(),
                                   getattr(l_b, name).detach().numpy(), rtol=0, atol=1e-8)
    X = torch.tensor(np.random.default_rng(7).normal(size=(150, l_a.n_inputs)))
    with torch.no_grad():
        np.testing.assert_allclose(l_a(X).numpy(), l_b(X).numpy(), rtol=0, atol=1e-8)


@pytest.mark.skipif(hybrid.numba_kernels is None, reason="numba not installed")
@pytest.mark.parametrize("rule", ["adam", "matlab"])
@pytest.mark.parametrize("kw", GRIDS)
def test_numba_epoch_follows_the_torch_implementation(kw, rule, monkeypatch):
    """Same training trajectory (RMSE per epoch, premises, outputs) as the torch code."""
    tr_nb, l_nb = _fit_path(kw, rule, "numba", monkeypatch)
    tr_t, l_t = _fit_path(kw, rule, "torch", monkeypatch)
    _assert_same_fit(tr_nb, l_nb, tr_t, l_t)


@pytest.mark.skipif(hybrid.numba_kernels is None, reason="numba not installed")
def test_numba_epoch_with_scipy_blas_follows_the_torch_implementation(monkeypatch):
    """Without MKL (torch builds that do not export it), the kernels call SciPy's BLAS with
    32-bit integers: same trajectory as the torch code."""
    nbk = hybrid.numba_kernels
    fn, int_type, local = nbk._find_dgemm(prefer_mkl=False)
    assert int_type is np.int32 and local is None
    kw = dict(n_inputs=3, n_mfs=[2, 3, 2])
    tr_t, l_t = _fit_path(kw, "adam", "torch", monkeypatch)
    monkeypatch.setattr(nbk, "DGEMM", fn)
    monkeypatch.setattr(nbk, "BLAS_INT", int_type)
    monkeypatch.setattr(nbk, "MKL_SET_LOCAL_THREADS", local)
    tr_nb, l_nb = _fit_path(kw, "adam", "numba", monkeypatch)
    assert tr_nb._ws.blas[1].dtype == np.int32
    _assert_same_fit(tr_nb, l_nb, tr_t, l_t)


@pytest.mark.skipif(hybrid.numba_kernels is None, reason="numba not installed")
@pytest.mark.parametrize("kw", GRIDS)
def test_numba_gradient_matches_autograd(kw):
    kw = dict(kw)
    layer, X, Y = _layer(kw.pop("n_inputs"), 2, seed=8, **kw)
    tr = HybridTrainer(layer, step_rule="adam", lr=0.1, ridge=1e-3)
    for _ in range(4):
        tr.step(X, Y)
    assert type(tr._ws) is NumbaGridEpoch
    gc, gl = tr.premise_gradient(X, Y)
    rc, rl = _autograd_premise_gradient(layer, X, Y)
    np.testing.assert_allclose(gc.numpy(), rc, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(gl.numpy(), rl, rtol=1e-9, atol=1e-13)


@pytest.mark.skipif(hybrid.numba_kernels is None, reason="numba not installed")
def test_numba_epoch_is_bit_reproducible_and_one_step_matches_hand_written_adam():
    """Two fits give bit-identical histories; one premise step equals Adam's first step
    written out here (m = (1-b1) g, v = (1-b2) g^2, step = lr m_hat / (sqrt(v_hat) + eps))."""
    kw = dict(n_mfs=[2, 3, 2])
    runs = []
    for _ in range(2):
        layer, X, Y = _layer(3, 2, seed=9, **kw)
        tr = HybridTrainer(layer, step_rule="adam", lr=0.1, ridge=1e-3)
        tr.fit(X, Y, 15)
        runs.append(np.array(tr.history))
    np.testing.assert_array_equal(runs[0], runs[1])
    layer, X, Y = _layer(3, 2, seed=9, **kw)
    tr = HybridTrainer(layer, step_rule="adam", lr=0.1, ridge=1e-3, keep_best=False)
    tr.step(X, Y)
    gc, gl = _autograd_premise_gradient(layer, X, Y)
    c0, s0 = layer.centres.detach().numpy().copy(), layer.log_sigma.detach().numpy().copy()
    tr.step(X, Y)
    for g, p0, p1 in ((gc, c0, layer.centres), (gl, s0, layer.log_sigma)):
        m_hat = (1 - 0.9) * g / (1 - 0.9)
        v_hat = (1 - 0.999) * g * g / (1 - 0.999)
        np.testing.assert_allclose(p1.detach().numpy(), p0 - 0.1 * m_hat / (np.sqrt(v_hat) + 1e-8),
                                   rtol=0, atol=1e-12)


def test_numpy_epoch_runs_when_numba_is_unavailable(monkeypatch):
    """Without the compiled kernels (numba not importable) grid rule bases use the general
    NumPy workspace, which still gives the least-squares optimum."""
    monkeypatch.setattr(hybrid, "numba_kernels", None)
    layer, X, Y = _layer(3, 2, seed=10, n_mfs=2)
    tr = HybridTrainer(layer, step_rule="adam", lr=0.1, ridge=1e-3)
    for _ in range(3):
        tr.step(X, Y)
    assert type(tr._ws) is FastEpoch and not tr._ws.grid
    phi, theta_ref = _ridge_lstsq_reference(layer, X, Y, 1e-3)
    theta = layer.consequents.detach().reshape(2, -1).T
    assert float((phi @ theta - phi @ theta_ref).abs().max()) <= 1e-9
