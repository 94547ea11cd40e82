"""First-order Sugeno ANFIS as a torch module (Jang 1993).

Layer 1: Gaussian membership functions ``mu = exp(-0.5 ((x - c) / sigma)^2)`` per input, with
``sigma = exp(log_sigma)`` (positive by parametrisation, never clamped).
Layer 2: product t-norm over the rule base, computed as a *sum of log-memberships*.
Layer 3: normalisation of the firing strengths as a softmax over rules in log space, so nothing
underflows or divides 0/0 with many inputs or inputs far outside the training range.
Layers 4-5: linear consequents per rule and output (one coefficient per input plus a bias) and the
weighted sum ``y_o = sum_r wbar_r (a_or . x + b_or)``.

Representation (shared by both rule bases): per input ``i`` a padded table of ``M`` membership
functions (``centres[i, j]``, ``log_sigma[i, j]``) and an integer table ``rule_mf[r, i]`` naming the
MF that rule ``r`` uses on input ``i``.  The log firing strengths are one matrix product
``logmu.reshape(B, n*M) @ S`` with a 0/1 selection matrix ``S``.  A grid partition has ``M = m``
MFs per input and ``m^n`` rules; a clustered rule base has one MF per rule on every input
(``M = R``, ``rule_mf[r, i] = r``).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import torch
from torch import nn

from gearnet.models.anfis.rulebase import cluster_init, grid_init

__all__ = ["DEFAULT_MAX_RULES", "ANFISLayer"]

DEFAULT_MAX_RULES = 512
_CROSS_HALF = 2.0 * math.sqrt(2.0 * math.log(2.0))  # 2.3548: neighbours cross at mu = 0.5


def _as_mf_list(n_mfs: int | list[int] | tuple[int, ...], n_inputs: int) -> list[int]:
    if isinstance(n_mfs, (int, np.integer)):
        mfs = [int(n_mfs)] * n_inputs
    else:
        mfs = [int(m) for m in n_mfs]
        if len(mfs) != n_inputs:
            raise ValueError(
                f"n_mfs: got {len(mfs)} values {mfs} for {n_inputs} inputs; expected one per input"
            )
    for m in mfs:
        if m < 1:
            raise ValueError(f"n_mfs: got {n_mfs!r}; expected integers >= 1")
    return mfs


class ANFISLayer(nn.Module):
    """First-order Sugeno ANFIS with Gaussian MFs.

    Parameters
    ----------
    n_inputs, n_outputs:
        Input width and number of outputs (one consequent set per output).
    n_mfs:
        MFs per input for the grid partition (an int, or one int per input).
    rules:
        ``"grid"`` (every MF combination, ``prod(n_mfs)`` rules) or ``"cluster"`` (one rule per
        cluster of the training inputs; ``n_rules`` rules).
    n_rules:
        Rule count for ``rules="cluster"`` (ignored for grid).
    cluster_method:
        ``"kmeans"`` (scikit-learn) or ``"fcm"`` (fuzzy c-means, exponent 2) for the cluster init.
    max_rules:
        Upper limit on the grid rule count; a larger grid raises ``ValueError``.
    dtype:
        Parameter dtype (float64 by default: the least-squares step needs it).
    """

    def __init__(
        self,
        n_inputs: int,
        n_outputs: int = 1,
        n_mfs: int | list[int] = 2,
        rules: str = "grid",
        n_rules: int | None = None,
        cluster_method: str = "kmeans",
        max_rules: int = DEFAULT_MAX_RULES,
        random_state: int | None = 0,
        dtype: torch.dtype = torch.float64,
    ) -> None:
        super().__init__()
        if int(n_inputs) < 1:
            raise ValueError(f"n_inputs: got {n_inputs!r}; expected an integer >= 1")
        if int(n_outputs) < 1:
            raise ValueError(f"n_outputs: got {n_outputs!r}; expected an integer >= 1")
        if rules not in ("grid", "cluster"):
            raise ValueError(f"rules: got {rules!r}; expected 'grid' or 'cluster'")
        if cluster_method not in ("kmeans", "fcm"):
            raise ValueError(f"cluster_method: got {cluster_method!r}; expected 'kmeans' or 'fcm'")
        self.n_inputs = int(n_inputs)
        self.n_outputs = int(n_outputs)
        self.rules = rules
        self.cluster_method = cluster_method
        self.max_rules = int(max_rules)
        self.random_state = random_state
        if rules == "grid":
            self.n_mfs = _as_mf_list(n_mfs, self.n_inputs)
            count = math.prod(self.n_mfs)
            if count > self.max_rules:
                raise ValueError(
                    f"rules='grid' with n_mfs={self.n_mfs} on {self.n_inputs} inputs gives {count} "
                    f"rules, over the limit max_rules={self.max_rules}; use rules='cluster' "
                    f"(one rule per cluster) or fewer inputs/MFs"
                )
            n_rules_eff = count
            m_max = max(self.n_mfs)
            rule_mf = torch.tensor(
                list(itertools.product(*[range(m) for m in self.n_mfs])), dtype=torch.long
            ).reshape(count, self.n_inputs)
        else:
            if n_rules is None or int(n_rules) < 1:
                raise ValueError(
                    f"n_rules: got {n_rules!r}; rules='cluster' needs an integer >= 1 (one rule per "
                    f"cluster)"
                )
            n_rules_eff = int(n_rules)
            if n_rules_eff > self.max_rules:
                raise ValueError(
                    f"n_rules: got {n_rules_eff}, over the limit max_rules={self.max_rules}"
                )
            self.n_mfs = [n_rules_eff] * self.n_inputs
            m_max = n_rules_eff
            rule_mf = torch.arange(n_rules_eff).unsqueeze(1).expand(n_rules_eff, self.n_inputs)
        self.n_rules = n_rules_eff
        self.m_max = m_max
        # selection matrix S[(i, j), r] = 1 when rule r uses MF j on input i
        sel = torch.zeros(self.n_inputs * m_max, n_rules_eff, dtype=dtype)
        rows = (torch.arange(self.n_inputs).unsqueeze(0) * m_max + rule_mf).reshape(-1)
        cols = torch.arange(n_rules_eff).repeat_interleave(self.n_inputs)
        sel[rows, cols] = 1.0
        self.register_buffer("rule_mf", rule_mf.contiguous().clone())
        self.register_buffer("selection", sel)
        # valid[i, j]: MF j exists on input i (grid with unequal MF counts pads the table)
        valid = torch.zeros(self.n_inputs, m_max, dtype=torch.bool)
        for i, m in enumerate(self.n_mfs):
            valid[i, :m] = True
        self.register_buffer("mf_valid", valid)
        self.register_buffer("initialised", torch.zeros((), dtype=torch.bool))
        self.centres = nn.Parameter(torch.zeros(self.n_inputs, m_max, dtype=dtype))
        self.log_sigma = nn.Parameter(torch.zeros(self.n_inputs, m_max, dtype=dtype))
        # consequents[o, r, k]: k < n_inputs -> coefficient of input k; k = n_inputs -> bias
        self.consequents = nn.Parameter(
            torch.zeros(self.n_outputs, n_rules_eff, self.n_inputs + 1, dtype=dtype)
        )
        if rules == "grid":
            # a usable default before init_from_data: MFs evenly spread over [-1, 1]
            self._set_grid(np.tile([[-1.0], [1.0]], (1, self.n_inputs)))

    # ----------------------------------------------------------------------------------------
    @property
    def n_consequent_params(self) -> int:
        """Consequent parameters per output: ``n_rules * (n_inputs + 1)``."""
        return self.n_rules * (self.n_inputs + 1)

    def extra_repr(self) -> str:
        """The sizes and the rule base, shown by ``repr(layer)``.

        Examples
        --------
        >>> ANFISLayer(2, 1, n_mfs=2)
        ANFISLayer(n_inputs=2, n_outputs=1, rules='grid', n_mfs=[2, 2], n_rules=4)
        """
        return (
            f"n_inputs={self.n_inputs}, n_outputs={self.n_outputs}, rules={self.rules!r}, "
            f"n_mfs={self.n_mfs if self.rules == 'grid' else None}, n_rules={self.n_rules}"
        )

    def _set_grid(self, X: np.ndarray) -> None:
        c, s = grid_init(X, self.n_mfs, self.m_max)
        with torch.no_grad():
            self.centres.copy_(torch.as_tensor(c, dtype=self.centres.dtype))
            self.log_sigma.copy_(torch.as_tensor(np.log(s), dtype=self.log_sigma.dtype))

    def init_from_data(self, X: np.ndarray | torch.Tensor) -> ANFISLayer:
        """Place the premise MFs from training inputs ``X`` [n_samples, n_inputs].

        grid: centres evenly spaced from each input's min to max, sigma = spacing / 2.3548 so
        neighbouring MFs cross at 0.5.  cluster: k-means or fuzzy c-means centres, sigma = the
        (membership-weighted) spread of each cluster along each input.  Consequents reset to 0.
        """
        X = np.asarray(X.detach().cpu().numpy() if torch.is_tensor(X) else X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_inputs:
            raise ValueError(
                f"X: got shape {X.shape}; expected [n_samples, {self.n_inputs}] (n_inputs)"
            )
        if not np.all(np.isfinite(X)):
            raise ValueError("X: contains NaN or inf; expected finite inputs")
        if self.rules == "grid":
            self._set_grid(X)
        else:
            c, s = cluster_init(X, self.n_rules, self.cluster_method, self.random_state)
            with torch.no_grad():
                self.centres.copy_(torch.as_tensor(c.T, dtype=self.centres.dtype))
                self.log_sigma.copy_(torch.as_tensor(np.log(s.T), dtype=self.log_sigma.dtype))
        with torch.no_grad():
            self.consequents.zero_()
            self.initialised.fill_(True)
        return self

    # ----------------------------------------------------------------------------------------
    def log_memberships(self, x: torch.Tensor) -> torch.Tensor:
        """log mu [batch, n_inputs, m_max] (padded MFs hold finite junk; S never selects them)."""
        z = (x.unsqueeze(-1) - self.centres) * torch.exp(-self.log_sigma)
        return -0.5 * z * z

    def log_firing(self, x: torch.Tensor) -> torch.Tensor:
        """Unnormalised log firing strengths [batch, n_rules] (product t-norm = sum of logs)."""
        lm = self.log_memberships(x)
        return lm.reshape(lm.shape[0], -1) @ self.selection

    def firing(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised firing strengths wbar [batch, n_rules] (rows sum to 1)."""
        x = self._check_input(x)
        return torch.softmax(self.log_firing(x), dim=-1)

    def design_matrix(self, x: torch.Tensor, wbar: torch.Tensor | None = None) -> torch.Tensor:
        """Least-squares regressors Phi [batch, n_rules * (n_inputs + 1)]: wbar_r * [x, 1]."""
        x = self._check_input(x)
        if wbar is None:
            wbar = torch.softmax(self.log_firing(x), dim=-1)
        xt = torch.cat([x, torch.ones_like(x[:, :1])], dim=1)
        return (wbar.unsqueeze(-1) * xt.unsqueeze(1)).reshape(x.shape[0], -1)

    def _check_input(self, x: torch.Tensor) -> torch.Tensor:
        if x.ndim != 2 or x.shape[1] != self.n_inputs:
            raise ValueError(
                f"x: got shape {tuple(x.shape)}; expected [batch, {self.n_inputs}] (n_inputs)"
            )
        return x.to(self.centres.dtype)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The layer's outputs: the firing-weighted sum of the rules' linear consequents.

        Parameters
        ----------
        x : torch.Tensor
            Inputs ``[batch, n_inputs]`` (cast to the layer's dtype).

        Returns
        -------
        torch.Tensor
            ``y [batch, n_outputs]``, ``y[b, o] = sum_r wbar[b, r] (consequents[o, r] . [x_b, 1])``.

        Raises
        ------
        ValueError
            ``x`` is not ``[batch, n_inputs]``.
        """
        x = self._check_input(x)
        wbar = torch.softmax(self.log_firing(x), dim=-1)  # [B, R]
        xt = torch.cat([x, torch.ones_like(x[:, :1])], dim=1)  # [B, n+1]
        # f[b, o, r] = consequents[o, r, :] . xt[b]
        f = (xt @ self.consequents.reshape(-1, self.n_inputs + 1).T).reshape(
            x.shape[0], self.n_outputs, self.n_rules
        )
        return (f * wbar.unsqueeze(1)).sum(-1)

    # ----------------------------------------------------------------------------------------
    def config(self) -> dict[str, Any]:
        """The constructor arguments that rebuild a layer of this shape (``ANFISLayer(**config)``;
        ``dtype`` as a name); the parameters are in :meth:`to_dict`.

        Examples
        --------
        >>> ANFISLayer(2, 1, n_mfs=2).config()["n_mfs"]
        [2, 2]
        """
        return {
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "n_mfs": list(self.n_mfs) if self.rules == "grid" else 2,
            "rules": self.rules,
            "n_rules": self.n_rules if self.rules == "cluster" else None,
            "cluster_method": self.cluster_method,
            "max_rules": self.max_rules,
            "random_state": self.random_state,
            "dtype": str(self.centres.dtype).removeprefix("torch."),
        }

    def to_dict(self) -> dict[str, Any]:
        """Config plus CPU copies of every parameter and buffer (for checkpoints)."""
        return {
            "config": self.config(),
            "state": {k: v.detach().cpu().clone() for k, v in self.state_dict().items()},
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ANFISLayer:
        """Rebuild a layer saved with :meth:`to_dict` (exact round trip)."""
        if not isinstance(d, dict) or "config" not in d or "state" not in d:
            raise ValueError("d: expected a dict with keys 'config' and 'state' (from to_dict())")
        cfg = dict(d["config"])
        dtype = getattr(torch, cfg.pop("dtype", "float64"))
        layer = cls(**cfg, dtype=dtype)
        layer.load_state_dict(d["state"])
        return layer
