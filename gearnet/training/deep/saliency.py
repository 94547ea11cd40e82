"""Where in the revolution a learned feature responds: occlusion maps over the shaft angle.

For ``model.input=angle`` sample ``j`` of a model input lies at ``360 j / samples_per_rev``
degrees from the window's first sample.  :func:`angle_occlusion` blanks one stretch of the input
at a time (set to 0, the training mean of the normalised input) and records how much each learned
feature ``f_k`` (the ANFIS inputs) moves, ``|f_k(x) - f_k(x without the stretch)|``, for example
windows (the first training window of each class).  The stretch is half a tooth pitch wide
(``samples_per_rev / (2 teeth)`` samples) and slides by half its width, so the map resolves the
tooth a feature reacts to (Zeiler & Fergus 2014, "Visualizing and understanding convolutional
networks", occlusion sensitivity).  A local fault acts at one tooth, so a feature that tracks it
responds at that tooth's angle in each revolution; :func:`plot_angle_saliency` draws the signal and
the maps over the angle with the tooth pitch (``360 / teeth`` degrees) marked.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from matplotlib.figure import Figure

__all__ = ["angle_occlusion", "plot_angle_saliency"]


@torch.no_grad()
def angle_occlusion(net, x: torch.Tensor, y: torch.Tensor, samples_per_rev: int, teeth: int,
                    per_class: int = 1) -> tuple[np.ndarray, np.ndarray, dict]:
    """``(centres_deg [P], change [n_examples, k, P], {"x", "y"})`` for the first ``per_class``
    windows of each class in ``x [B, C, L]``; ``net.features(x) -> [B, k]`` (run in eval mode)."""
    y = torch.as_tensor(y)
    spr, length = int(samples_per_rev), int(x.shape[-1])
    if length % spr:
        raise ValueError(f"{length} angle samples are not whole revolutions of {spr}")
    width = max(1, spr // (2 * int(teeth)))
    step = max(1, width // 2)
    starts = np.arange(0, length - width + 1, step)
    picks = [int(i) for c in torch.unique(y) for i in torch.nonzero(y == c).reshape(-1)[:per_class]]
    xs = x[picks].detach().clone()
    was = getattr(net, "training", False)
    net.eval()
    device = next(iter(net.parameters()), torch.empty(0)).device
    try:
        maps = []
        for i in range(xs.shape[0]):
            base = net.features(xs[i : i + 1].to(device))  # [1, k]
            changes = []
            for s in range(0, starts.size, 64):
                batch = xs[i : i + 1].repeat(min(64, starts.size - s), 1, 1)
                for row, st in enumerate(starts[s : s + 64]):
                    batch[row, :, st : st + width] = 0.0
                changes.append((net.features(batch.to(device)) - base).abs().cpu())
            maps.append(torch.cat(changes).T)  # [k, P]
    finally:
        net.train(was)
    centres = (starts + width / 2.0) * 360.0 / spr
    return centres, torch.stack(maps).double().numpy(), {"x": xs.double().numpy(), "y": y[picks].numpy()}


def plot_angle_saliency(centres_deg: np.ndarray, saliency: np.ndarray, examples: dict, feature_names: Sequence[str],
                        class_names: Sequence[str], *, teeth: int, samples_per_rev: int) -> Figure:
    """One row per example window: the input (channel 0) over the angle, and each feature's
    occlusion map (scaled to its maximum); tooth pitch marked every ``360 / teeth`` deg."""
    n, k, _ = saliency.shape
    deg = np.arange(examples["x"].shape[-1]) * 360.0 / int(samples_per_rev)
    fig = Figure(figsize=(10.0, 2.2 * n + 0.6), layout="constrained")
    axes = fig.subplots(n, 1, squeeze=False, sharex=True)[:, 0]
    for i, ax in enumerate(axes):
        sig = examples["x"][i, 0]
        ax.plot(deg, sig / max(np.abs(sig).max(), 1e-300), color="0.75", lw=0.6, label="input (scaled)")
        for j in range(k):
            s = saliency[i, j]
            ax.plot(centres_deg, s / max(s.max(), 1e-300), lw=1.0, label=f"change of {feature_names[j]}")
        for t in np.arange(0.0, deg[-1] + 1e-9, 360.0 / int(teeth)):
            ax.axvline(t, color="0.9", lw=0.5, zorder=0)
        for r in np.arange(0.0, deg[-1] + 1e-9, 360.0):
            ax.axvline(r, color="0.5", lw=0.8, zorder=0)
        ax.set_ylabel(str(class_names[int(examples["y"][i])]))
        ax.set_ylim(-1.05, 1.05)
    axes[0].legend(fontsize=6, ncol=min(k + 1, 4), loc="lower right")
    axes[-1].set_xlabel(f"shaft angle from the window start (deg); thin lines: tooth pitch 360/{teeth}")
    fig.suptitle("where in the revolution each learned feature responds\n(occlusion: |change of the feature| when "
                 "half a tooth pitch is blanked, scaled to its maximum)", fontsize=10)
    return fig
