"""The signal networks (gearnet.models.deep.cnn): shapes, gradients, determinism, the ANFIS head, the
least-squares step, feature naming and the angle occlusion map."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gearnet.models.anfis.layer import ANFISLayer
from gearnet.models.deep.cnn import (
    CNNANFIS,
    CNNClassifier,
    WDCNNTrunk,
    min_window_samples,
    network_from_dict,
    network_to_dict,
    trunk_out_length,
)


def _x(b=6, c=1, n=2048, seed=0):
    return torch.randn(b, c, n, generator=torch.Generator().manual_seed(seed))


def test_wdcnn_trunk_gives_the_papers_64_x_3_output_for_2048_samples():
    # Zhang et al. 2017, Table 1: 2048 input samples -> last pooling layer 3 x 64
    trunk = WDCNNTrunk(1, 2048)
    assert trunk_out_length(2048) == 3
    out = trunk.layers(_x())
    assert tuple(out.shape) == (6, 64, 3)
    assert trunk.out_features == 192 and tuple(trunk(_x()).shape) == (6, 192)
    first = trunk.layers[0]
    assert (first.kernel_size, first.stride, first.out_channels) == ((64,), (16,), 16)


def test_shapes_of_both_networks_for_several_window_lengths_and_channels():
    for n, c in ((2048, 1), (2560, 4), (min_window_samples(), 2)):
        x = _x(5, c, n)
        cnn = CNNClassifier(c, n, 3).eval()
        assert tuple(cnn(x).shape) == (5, 3) and tuple(cnn.features(x).shape) == (5, 100)
        net = CNNANFIS(c, n, 3, n_features=4).eval()
        z = net.features(x)
        assert z.dtype == torch.float64 and tuple(z.shape) == (5, 4)
        assert tuple(net(x).shape) == (5, 3) and net.head.n_rules == 16


def test_too_short_windows_are_refused_naming_the_length_needed():
    n = min_window_samples()
    assert trunk_out_length(n) >= 1 > trunk_out_length(n - 1)
    with pytest.raises(ValueError, match=f"at least {n} samples, got {n - 1}"):
        CNNANFIS(1, n - 1, 2)


def test_cnn_anfis_head_is_the_existing_anfis_layer_on_the_learned_features():
    torch.manual_seed(0)
    net = CNNANFIS(2, 1024, 3, n_features=3, n_mfs=2).eval()
    x = _x(8, 2, 1024)
    with torch.no_grad():
        net.head.init_from_data(net.features(x))
        net.head.consequents.normal_()
        layer = ANFISLayer.from_dict(net.head.to_dict())
        assert isinstance(net.head, ANFISLayer)
        torch.testing.assert_close(net(x), layer(net.features(x)), rtol=0, atol=0)
        # the checkpoint round trip is exact
        again = network_from_dict(network_to_dict(net))
        torch.testing.assert_close(again(x), net(x), rtol=0, atol=0)


def test_gradients_of_the_cnn_anfis_match_finite_differences_and_reach_every_parameter():
    torch.manual_seed(1)
    n = min_window_samples()
    net = CNNANFIS(1, n, 2, n_features=2).double().eval()
    x = _x(2, 1, n, seed=3).double()
    with torch.no_grad():
        net.head.init_from_data(net.features(x))
        net.head.consequents.normal_()
    xg = x[:1].clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda v: net(v), (xg,), eps=1e-6, atol=1e-5)
    # in training mode a cross-entropy step reaches every parameter with finite gradients
    net.train()
    loss = torch.nn.functional.cross_entropy(net(_x(6, 1, n, seed=4).double()), torch.tensor([0, 1, 0, 1, 0, 1]))
    loss.backward()
    for name, p in net.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, name


def _tiny_inputs(n_per=12, n=1024, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    x = rng.normal(size=(2 * n_per, 1, n)) * 0.3 + np.sin(2 * np.pi * t / 32.0)
    x[n_per:, 0, ::97] += 3.0
    y = np.repeat([0, 1], n_per)
    return torch.as_tensor(x, dtype=torch.float32), torch.as_tensor(y)


def _train(arch, hybrid=False, seed=5, epochs=3):
    import pytorch_lightning as pl

    from gearnet.models.deep.lightning_module import SignalModule

    x, y = _tiny_inputs()
    pl.seed_everything(seed, verbose=False)
    cfg = {"in_channels": 1, "n_samples": 1024, "n_classes": 2}
    if arch == "cnn_anfis":
        cfg |= {"n_features": 2, "random_state": seed}
    module = SignalModule(arch, cfg, lr=3e-3, hybrid=hybrid)
    module.prepare(x, y, batch_size=8)
    loader = torch.utils.data.DataLoader(torch.utils.data.TensorDataset(x, y), batch_size=8, shuffle=True,
                                         generator=torch.Generator().manual_seed(seed))
    trainer = pl.Trainer(max_epochs=epochs, accelerator="cpu", deterministic=True, logger=False,
                         enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(module, loader)
    return module, x, y


@pytest.mark.parametrize("arch,hybrid", [("cnn", False), ("cnn_anfis", False), ("cnn_anfis", True)])
def test_training_is_deterministic_for_a_seed(arch, hybrid):
    a, x, _ = _train(arch, hybrid)
    b, _, _ = _train(arch, hybrid)
    c, _, _ = _train(arch, hybrid, seed=6)
    for (name, pa), (_, pb) in zip(a.net.state_dict().items(), b.net.state_dict().items(), strict=True):
        assert torch.equal(pa, pb), name
    assert not torch.equal(a.run_eval(x), c.run_eval(x))


def test_hybrid_step_solves_the_ridge_least_squares_problem_of_the_consequents():
    module, x, y = _train("cnn_anfis", hybrid=True, epochs=1)
    module.solve_consequents()
    head = module.net.head
    with torch.no_grad():
        z = module.run_eval(x, "features")
        phi = head.design_matrix(z).numpy()
    T = np.eye(2)[y.numpy()]
    G = phi.T @ phi
    lam = 0.1 * np.diag(G)  # relative ridge 0.1, the classifiers' default (model.ridge: null)
    theta = np.linalg.solve(G + np.diag(lam), phi.T @ T)  # [P, O]
    got = head.consequents.detach().numpy().reshape(2, -1).T
    np.testing.assert_allclose(got, theta, rtol=1e-6, atol=1e-9)


def test_hybrid_needs_the_anfis_head():
    from gearnet.models.deep.lightning_module import SignalModule

    with pytest.raises(ValueError, match="model.hybrid=true needs model=cnn_anfis"):
        SignalModule("cnn", {"in_channels": 1, "n_samples": 1024, "n_classes": 2}, hybrid=True)


# -- feature naming ------------------------------------------------------------------------------------
def test_feature_naming_picks_the_most_correlated_candidate_with_pearson_r():
    from gearnet.models.deep.feature_naming import describe, name_features

    rng = np.random.default_rng(0)
    n = 200
    kurt, rms, const = rng.normal(size=n), rng.normal(size=n), np.full(n, 3.0)
    cand = np.stack([rms, kurt, const, rms + kurt], 1)
    names = ["rms", "kurtosis", "flat", "sum"]
    f1 = 2.0 * kurt + 0.3 * rng.normal(size=n)   # tracks kurtosis
    f2 = -rms                                     # rms, negative sign, r = -1
    f3 = np.full(n, 1.0)                          # constant: nothing to name
    entries = name_features(np.stack([f1, f2, f3], 1), cand, names)
    r_ref = np.corrcoef(f1, kurt)[0, 1]
    assert entries[0]["tracks"] == "kurtosis" and entries[0]["r"] == pytest.approx(r_ref, abs=1e-12)
    assert entries[0]["top"][1][0] == "sum"
    assert entries[0]["top"][1][1] == pytest.approx(np.corrcoef(f1, rms + kurt)[0, 1], abs=1e-12)
    assert "flat" not in [t[0] for t in entries[0]["top"]]
    assert entries[1]["tracks"] == "rms" and entries[1]["r"] == pytest.approx(-1.0, abs=1e-12)
    assert entries[2]["tracks"] is None
    assert describe(entries[0]) == f"feature 1 ~ kurtosis (r = {r_ref:.2f})"


# -- occlusion over the angle ----------------------------------------------------------------------------
class _Window(torch.nn.Module):
    """A "network" whose one feature is the energy of the input between two angle samples."""

    def __init__(self, lo, hi):
        super().__init__()
        self.lo, self.hi = lo, hi
        self.w = torch.nn.Parameter(torch.ones(1))

    def features(self, x):
        return (x[..., self.lo : self.hi] ** 2).sum((1, 2))[:, None] * self.w


def test_occlusion_map_responds_exactly_where_the_feature_looks():
    from gearnet.training.deep.saliency import angle_occlusion

    spr, teeth = 256, 8  # half a tooth pitch = 16 samples, stride 8
    x = torch.randn(4, 1, 2 * spr, generator=torch.Generator().manual_seed(0)) + 1.0
    y = torch.tensor([0, 0, 1, 1])
    centres, change, ex = angle_occlusion(_Window(100, 120), x, y, spr, teeth)
    assert change.shape == (2, 1, centres.size) and list(ex["y"]) == [0, 1]
    width = spr // (2 * teeth)
    starts = np.round(centres * spr / 360.0 - width / 2).astype(int)
    overlaps = (starts < 120) & (starts + width > 100)
    assert (change[:, 0, overlaps] > 0).all() and (change[:, 0, ~overlaps] == 0).all()
    # the map sits at 100..120 samples = 140.6..168.8 deg
    assert centres[overlaps].min() > 100 * 360 / spr - width * 360 / spr
