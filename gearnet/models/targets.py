"""Output modes for ANFIS classification.

``classification``: one output per class, trained on one-hot targets with squared error (both
hybrid steps); class = argmax of the outputs; probabilities = softmax of the outputs.
``regression``: the paper's setup -- one output regressing a numeric class code (detection:
2 = healthy, 10 = faulty; M classes: 1..M unless given), class = nearest code (for 2/10 the
threshold is 6); "probabilities" = softmax of -(output - code)^2 / (2 s^2) with s half the
smallest code spacing, which peaks at the nearest code (a convenience, not calibrated).
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["default_codes", "check_codes", "n_outputs_for", "encode", "decode", "probabilities"]

OUTPUT_MODES = ("classification", "regression")


def default_codes(n_classes: int) -> list[float]:
    """The paper's detection codes (2, 10) for two classes; 1..M otherwise."""
    return [2.0, 10.0] if n_classes == 2 else [float(k) for k in range(1, n_classes + 1)]


def check_codes(class_codes, n_classes: int) -> list[float]:
    """The least-squares class codes of the regression output mode, checked.

    Parameters
    ----------
    class_codes : sequence of float or None
        One code per class; None for :func:`default_codes`.
    n_classes : int
        The number of classes.

    Returns
    -------
    list of float
        The codes.

    Raises
    ------
    ValueError
        If there is not one code per class, or the codes are not distinct finite numbers.

    Examples
    --------
    >>> check_codes(None, 2)
    [2.0, 10.0]
    >>> check_codes([1, 2, 3], 3)
    [1.0, 2.0, 3.0]
    """
    if class_codes is None:
        return default_codes(n_classes)
    codes = [float(c) for c in class_codes]
    if len(codes) != n_classes:
        raise ValueError(
            f"class_codes: got {len(codes)} codes {codes} for {n_classes} classes; expected one "
            f"per class"
        )
    if len(set(codes)) != len(codes) or not np.all(np.isfinite(codes)):
        raise ValueError(f"class_codes: got {codes}; expected distinct finite numbers")
    return codes


def n_outputs_for(output_mode: str, n_classes: int) -> int:
    """The number of model outputs of an output mode.

    Parameters
    ----------
    output_mode : str
        ``"classification"`` or ``"regression"``.
    n_classes : int
        The number of classes.

    Returns
    -------
    int
        ``n_classes`` for classification, 1 for regression.

    Raises
    ------
    ValueError
        For another output mode.

    Examples
    --------
    >>> n_outputs_for("classification", 3), n_outputs_for("regression", 3)
    (3, 1)
    """
    if output_mode not in OUTPUT_MODES:
        raise ValueError(
            f"output_mode: got {output_mode!r}; expected 'classification' or 'regression'"
        )
    return n_classes if output_mode == "classification" else 1


def encode(y_idx: torch.Tensor, output_mode: str, n_classes: int, codes: list[float] | None,
           dtype=torch.float64) -> torch.Tensor:
    """Class indices [B] -> least-squares targets [B, n_outputs]."""
    y_idx = y_idx.long()
    if output_mode == "classification":
        return torch.nn.functional.one_hot(y_idx, n_classes).to(dtype)
    table = torch.tensor(check_codes(codes, n_classes), dtype=dtype, device=y_idx.device)
    return table[y_idx].unsqueeze(1)


def decode(out: torch.Tensor, output_mode: str, codes: list[float] | None) -> torch.Tensor:
    """Outputs [B, n_outputs] -> class indices [B]."""
    if output_mode == "classification":
        return out.argmax(dim=1)
    table = torch.tensor(codes, dtype=out.dtype, device=out.device)
    return (out - table).abs().argmin(dim=1)


def probabilities(out: torch.Tensor, output_mode: str, codes: list[float] | None) -> torch.Tensor:
    """Class probabilities from model outputs.

    Parameters
    ----------
    out : torch.Tensor
        ``[B, n_outputs]`` model outputs.
    output_mode : str
        ``"classification"``: a softmax over the outputs; ``"regression"``: a softmax over minus
        the squared distance of the one output to each class code, scaled by half the smallest gap
        between codes.
    codes : list of float or None
        The class codes (regression only).

    Returns
    -------
    torch.Tensor
        ``[B, n_classes]`` probabilities, rows summing to 1.
    """
    if output_mode == "classification":
        return torch.softmax(out, dim=1)
    table = torch.tensor(codes, dtype=out.dtype, device=out.device)
    srt = torch.sort(table).values
    s = 0.5 * float((srt[1:] - srt[:-1]).min()) if table.numel() > 1 else 1.0
    return torch.softmax(-((out - table) ** 2) / (2.0 * s * s), dim=1)
