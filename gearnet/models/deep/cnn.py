"""1-D CNNs on vibration windows: the WDCNN trunk, its softmax classifier and the CNN-ANFIS.

Both networks take a window as the model sees it, ``x [batch, channels, length]`` (float32: the
raw window, its angle-domain resampling or its TSA residual, normalised per channel with the
training split's mean and standard deviation; :mod:`gearnet.features.signal_inputs`), and share
one trunk, so the two differ only in their head:

* :class:`WDCNNTrunk` -- the "deep convolutional network with wide first-layer kernels" of Zhang,
  Peng, Li, Chen & Zhang (*Sensors* 2017, 17, 425, Table 1): a first convolution of 16 filters,
  kernel 64, stride 16 (the wide kernel, a learned filter bank over 64 samples), then four
  convolutions of kernel 3 with 32, 64, 64 and 64 filters (the last one unpadded), each followed
  by batch normalisation, ReLU and max-pooling by 2, flattened.  For a 2048-sample window the
  output is 64 x 3, as in the paper.  Windows shorter than :func:`min_window_samples` leave
  nothing for the last layer and are refused.
* :class:`CNNClassifier` (``model=cnn``) -- WDCNN: trunk -> fully connected 100 -> ReLU ->
  fully connected to the classes (logits; softmax gives probabilities).
* :class:`CNNANFIS` (``model=cnn_anfis``) -- trunk -> fully connected to ``k`` learned features
  -> batch normalisation without affine parameters (zero mean, unit variance over the training
  data; at inference the running statistics, so the ANFIS input range is stable while the trunk
  learns) -> the existing :class:`gearnet.models.anfis.layer.ANFISLayer` (Gaussian MFs, product
  t-norm, normalised firing strengths, linear consequents; float64) -> class scores.

:func:`network_to_dict` / :func:`network_from_dict` store a network as plain values and tensors
(``{"arch", "config", "state"}``), which is what checkpoints hold (``weights_only=True`` loads it).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from gearnet.models.anfis.layer import ANFISLayer

__all__ = [
    "trunk_out_length", "min_window_samples", "WDCNNTrunk", "CNNClassifier", "CNNANFIS", "build_network",
    "network_to_dict", "network_from_dict",
]

ARCHS = ("cnn", "cnn_anfis")

#: WDCNN layer widths (filters) and the wide first kernel (Zhang et al. 2017, Table 1)
WDCNN_WIDTHS = (16, 32, 64, 64, 64)
WDCNN_FIRST_KERNEL = 64
WDCNN_FIRST_STRIDE = 16
WDCNN_HIDDEN = 100


def _conv_len(n: int, kernel: int, stride: int, padding: int) -> int:
    return (n + 2 * padding - kernel) // stride + 1


def trunk_out_length(n_samples: int, first_kernel: int = WDCNN_FIRST_KERNEL,
                     first_stride: int = WDCNN_FIRST_STRIDE, n_layers: int = len(WDCNN_WIDTHS)) -> int:
    """Time steps left after the trunk for an input of ``n_samples`` (<= 0: too short)."""
    n = _conv_len(int(n_samples), first_kernel, first_stride, (first_kernel - first_stride) // 2) // 2
    for _ in range(n_layers - 2):
        n = _conv_len(n, 3, 1, 1) // 2
    return _conv_len(n, 3, 1, 0) // 2


def min_window_samples(first_kernel: int = WDCNN_FIRST_KERNEL, first_stride: int = WDCNN_FIRST_STRIDE,
                       n_layers: int = len(WDCNN_WIDTHS)) -> int:
    """The shortest input the trunk accepts."""
    n = first_kernel
    while trunk_out_length(n, first_kernel, first_stride, n_layers) < 1:
        n += 1
    return n


class WDCNNTrunk(nn.Module):
    """The convolutional part of WDCNN: ``[B, C, N] -> [B, widths[-1] * out_length]``."""

    def __init__(self, in_channels: int, n_samples: int, widths: tuple[int, ...] = WDCNN_WIDTHS,
                 first_kernel: int = WDCNN_FIRST_KERNEL, first_stride: int = WDCNN_FIRST_STRIDE) -> None:
        super().__init__()
        if int(in_channels) < 1:
            raise ValueError(f"in_channels: got {in_channels!r}; expected an integer >= 1")
        widths = tuple(int(w) for w in widths)
        if len(widths) < 2 or min(widths) < 1:
            raise ValueError(f"widths: got {widths!r}; expected at least 2 positive filter counts")
        self.out_length = trunk_out_length(n_samples, first_kernel, first_stride, len(widths))
        if self.out_length < 1:
            need = min_window_samples(first_kernel, first_stride, len(widths))
            raise ValueError(f"the CNN needs windows of at least {need} samples, got {n_samples} "
                             f"(use longer windows, e.g. data.window_samples=1024)")
        layers: list[nn.Module] = []
        c_in = int(in_channels)
        for i, w in enumerate(widths):
            if i == 0:
                conv = nn.Conv1d(c_in, w, first_kernel, stride=first_stride, padding=(first_kernel - first_stride) // 2)
            else:
                conv = nn.Conv1d(c_in, w, 3, padding=0 if i == len(widths) - 1 else 1)
            layers += [conv, nn.BatchNorm1d(w), nn.ReLU(), nn.MaxPool1d(2)]
            c_in = w
        self.layers = nn.Sequential(*layers)
        self.out_features = widths[-1] * self.out_length

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The flattened trunk output ``[B, out_features]`` of windows ``x [B, C, N]``.

        Examples
        --------
        >>> WDCNNTrunk(1, 2048)(torch.zeros(2, 1, 2048)).shape  # 64 filters x 3 steps
        torch.Size([2, 192])
        """
        return torch.flatten(self.layers(x), 1)


class CNNClassifier(nn.Module):
    """WDCNN (``model=cnn``): trunk -> FC ``hidden`` -> ReLU -> FC classes (logits)."""

    arch = "cnn"

    def __init__(self, in_channels: int, n_samples: int, n_classes: int, hidden: int = WDCNN_HIDDEN,
                 dropout: float = 0.0) -> None:
        super().__init__()
        if int(n_classes) < 2:
            raise ValueError(f"n_classes: got {n_classes!r}; expected >= 2")
        self._config = {"in_channels": int(in_channels), "n_samples": int(n_samples), "n_classes": int(n_classes),
                        "hidden": int(hidden), "dropout": float(dropout)}
        self.trunk = WDCNNTrunk(in_channels, n_samples)
        self.hidden = nn.Sequential(nn.Linear(self.trunk.out_features, int(hidden)), nn.ReLU(),
                                    nn.Dropout(float(dropout)))
        self.out = nn.Linear(int(hidden), int(n_classes))
        self.n_features = int(hidden)

    def config(self) -> dict[str, Any]:
        """The constructor arguments (``CNNClassifier(**config)`` rebuilds the network).

        Examples
        --------
        >>> CNNClassifier(1, 1024, 3).config()
        {'in_channels': 1, 'n_samples': 1024, 'n_classes': 3, 'hidden': 100, 'dropout': 0.0}
        """
        return dict(self._config)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The hidden layer ``[B, hidden]`` (what the head sees; the domain guard checks it)."""
        return self.hidden(self.trunk(x))

    def head(self, z: torch.Tensor) -> torch.Tensor:
        """Logits ``[B, n_classes]`` of the hidden layer's output ``z [B, hidden]``."""
        return self.out(z)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits ``[B, n_classes]`` of windows ``x [B, C, N]``: :meth:`head` of :meth:`features`."""
        return self.head(self.features(x))


class CNNANFIS(nn.Module):
    """``model=cnn_anfis``: trunk -> FC ``k`` -> batch normalisation (no affine) -> ANFISLayer.

    ``features(x)`` is the ANFIS input ``[B, k]`` (float64); ``head`` is an
    :class:`~gearnet.models.anfis.layer.ANFISLayer` with ``n_classes`` outputs whose outputs are the
    class scores (logits for cross-entropy training, one-hot targets for the least-squares step).
    """

    arch = "cnn_anfis"

    def __init__(self, in_channels: int, n_samples: int, n_classes: int, n_features: int = 4,
                 n_mfs: int | list[int] = 2, rules: str = "grid", n_rules: int | None = None,
                 random_state: int | None = 0) -> None:
        super().__init__()
        if int(n_classes) < 2:
            raise ValueError(f"n_classes: got {n_classes!r}; expected >= 2")
        if int(n_features) < 1:
            raise ValueError(f"model.n_features: got {n_features!r}; expected an integer >= 1")
        self.trunk = WDCNNTrunk(in_channels, n_samples)
        self.project = nn.Linear(self.trunk.out_features, int(n_features))
        self.norm = nn.BatchNorm1d(int(n_features), affine=False)
        self.head = ANFISLayer(int(n_features), int(n_classes), n_mfs=n_mfs, rules=rules, n_rules=n_rules,
                               random_state=random_state, dtype=torch.float64)
        self.n_features = int(n_features)
        self._config = {"in_channels": int(in_channels), "n_samples": int(n_samples), "n_classes": int(n_classes),
                        "n_features": int(n_features),
                        "n_mfs": list(n_mfs) if isinstance(n_mfs, (list, tuple)) else int(n_mfs),
                        "rules": str(rules), "n_rules": None if n_rules is None else int(n_rules),
                        "random_state": random_state}

    def config(self) -> dict[str, Any]:
        """The constructor arguments (``CNNANFIS(**config)`` rebuilds the network)."""
        return dict(self._config)

    def raw_features(self, x: torch.Tensor) -> torch.Tensor:
        """The learned features before normalisation ``[B, k]``."""
        return self.project(self.trunk(x))

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The normalised learned features ``[B, k]`` (float64): the ANFIS inputs."""
        return self.norm(self.raw_features(x)).to(self.head.centres.dtype)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Class scores ``[B, n_classes]`` (float64) of windows ``x [B, C, N]``: the ANFIS layer
        on :meth:`features`."""
        return self.head(self.features(x))


def build_network(arch: str, config: dict[str, Any]) -> nn.Module:
    """A network of ``arch`` (one of :data:`ARCHS`) from its ``config()``."""
    if arch == "cnn":
        return CNNClassifier(**config)
    if arch == "cnn_anfis":
        return CNNANFIS(**config)
    raise ValueError(f"network arch {arch!r} is not supported; valid: {list(ARCHS)}")


def network_to_dict(net: nn.Module) -> dict[str, Any]:
    """``{"arch", "config", "state"}``: plain values and CPU tensors (checkpoint payload)."""
    return {"arch": net.arch, "config": net.config(),
            "state": {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}}


def network_from_dict(d: dict[str, Any], source: str = "checkpoint") -> nn.Module:
    """Rebuild a network saved by :func:`network_to_dict` (exact round trip), in eval mode."""
    if not isinstance(d, dict) or not {"arch", "config", "state"} <= set(d):
        raise ValueError(f"{source}: the network entry must hold 'arch', 'config' and 'state'")
    net = build_network(str(d["arch"]), dict(d["config"]))
    try:
        net.load_state_dict(d["state"])
    except RuntimeError as exc:
        first = (str(exc).strip().splitlines() or [""])[0]
        raise ValueError(f"{source}: the {d['arch']} weights do not fit its config ({first})") from None
    return net.eval()
