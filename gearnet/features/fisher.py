"""Fisher-criterion feature ranking (Habbouche et al. 2025, Eqs. 48-49) and the classic Fisher score.

Per feature f and classes k with n_k samples, mean m_k and within-class scatter
``S_k = sum_{x in k} (x - m_k)^2 = n_k sigma_k^2`` (biased variance):

- ``criterion="pairwise"`` (paper Eq. 48, summed over unordered pairs i < j)::

      J = sum_{i<j} (m_i - m_j)^2 / (S_i + S_j)

- ``criterion="fisher_score"`` (Gu, Li & Han 2011; between- over within-class scatter)::

      F = sum_k n_k (m_k - m)^2 / sum_k S_k        (m: overall mean)

- ``JN_f (%) = 100 J_f / sum_g J_g`` (Eq. 49).

Edge cases: a zero denominator with a positive numerator (the feature is constant within the
classes but separates them) scores ``+inf`` and ranks first; 0/0 scores 0.  A class whose values
are all identical has scatter exactly 0 and its exact value as mean (no rounding residue).  When
some scores are infinite, JN shares 100 % equally among the infinite ones (the others get 0 %) and
a warning is logged; when all scores are 0, every JN is 0.  Ties keep the candidate order (channel
by channel, indicators in the paper's order): the sort is stable.  Fit on the training split only.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import logging
import os
from collections.abc import Sequence

import numpy as np

from gearnet.features.indicators import INDICATORS

__all__ = ["fisher_scores", "FisherRow", "FisherRanking", "rank_features", "plot_ranking"]

log = logging.getLogger(__name__)

CRITERIA = ("pairwise", "fisher_score")


def _class_stats(F: np.ndarray, y: np.ndarray):
    classes = np.unique(y)
    counts, means, scatters, const = [], [], [], []
    for k in classes:
        v = F[y == k]
        is_const = np.ptp(v, axis=0) == 0
        m = np.where(is_const, v[0], v.mean(axis=0))
        s = np.where(is_const, 0.0, ((v - m) ** 2).sum(axis=0))
        counts.append(v.shape[0])
        means.append(m)
        scatters.append(s)
        const.append(is_const)
    return classes, np.array(counts, float), np.array(means), np.array(scatters), np.array(const)


def _safe_div(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """num/den with x/0 = inf for x > 0 and 0/0 = 0 (num >= 0, den >= 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = num / den
    r = np.where(den == 0, np.where(num > 0, np.inf, 0.0), r)
    return r


def fisher_scores(F: np.ndarray, y: np.ndarray, criterion: str = "pairwise") -> np.ndarray:
    """Per-feature Fisher criterion of ``F`` [n_samples, n_features] for labels ``y`` [n_samples].

    Returns float64 [n_features], possibly ``inf`` (perfect separator, see module docstring).
    """
    F = np.asarray(F, dtype=np.float64)
    y = np.asarray(y)
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {list(CRITERIA)}, got {criterion!r}")
    if F.ndim != 2:
        raise ValueError(f"F must have shape [n_samples, n_features], got shape {F.shape}")
    if y.ndim != 1 or y.shape[0] != F.shape[0]:
        raise ValueError(f"y must have shape [{F.shape[0]}] to match F, got shape {y.shape}")
    bad = np.flatnonzero(~np.isfinite(F).all(axis=0))
    if bad.size:
        raise ValueError(f"F has NaN or inf in feature column(s) {bad.tolist()}; drop or fix those segments first")
    classes, n_k, m_k, s_k, const_k = _class_stats(F, y)
    if classes.size < 2:
        raise ValueError(f"Fisher ranking needs at least 2 classes in y, got {classes.tolist()}")
    if criterion == "pairwise":
        total = np.zeros(F.shape[1])
        for i in range(classes.size - 1):
            for j in range(i + 1, classes.size):
                total = total + _safe_div((m_k[i] - m_k[j]) ** 2, s_k[i] + s_k[j])
        return total
    column_const = np.ptp(F, axis=0) == 0
    m = F.mean(axis=0)
    between = np.where(column_const, 0.0, (n_k[:, None] * (m_k - m) ** 2).sum(axis=0))
    within = s_k.sum(axis=0)
    return _safe_div(between, within)


@dataclasses.dataclass(frozen=True)
class FisherRow:
    """One row of a Fisher ranking: ``rank`` (1 = best), indicator ``name``, ``channel``, the
    score ``J``, its share ``JN`` [%] of the total, and ``index``, the candidate's position
    (channel-major: ``channel * n_indicators + indicator``).
    """
    rank: int
    name: str
    channel: str
    J: float
    JN: float  # percent
    index: int  # candidate index (channel-major: channel * n_indicators + indicator)


@dataclasses.dataclass
class FisherRanking:
    """Ranking of the channel x indicator candidates; ``table`` is in rank order (best first)."""

    criterion: str
    names: tuple[str, ...]
    channels: tuple[str, ...]
    scores: np.ndarray  # J per candidate, candidate order
    jn_percent: np.ndarray  # JN % per candidate, candidate order
    order: np.ndarray  # candidate indices, best first

    @property
    def table(self) -> list[FisherRow]:
        """Every candidate as a :class:`FisherRow`, best first.

        Returns
        -------
        list of FisherRow
            One row per candidate, in ranking order.
        """
        k = len(self.names)
        return [
            FisherRow(rank=r + 1, name=self.names[i % k], channel=self.channels[i // k],
                      J=float(self.scores[i]), JN=float(self.jn_percent[i]), index=int(i))
            for r, i in enumerate(self.order)
        ]

    def top(self, k: int) -> list[FisherRow]:
        """The best ``k`` rows."""
        n = len(self.order)
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= n:
            raise ValueError(f"k must be an integer in [1, {n}] (the number of candidates), got {k!r}")
        return self.table[:k]

    def csv_text(self, selection=None) -> str:
        """The ranking as CSV text: ``rank,channel,name,J,JN_percent,candidate_index`` (``inf``
        for infinite J; the csv module's ``\\r\\n`` line ends).  With a ``selection``
        (:class:`gearnet.features.FeatureSelection` made from this ranking) two columns more:
        ``selected`` (1 or 0) and ``note``, which says why a candidate ranked above the cut was
        skipped (``redundancy=correlation``: its ``|r|`` with the selected feature it duplicates).

        Parameters
        ----------
        selection : FeatureSelection, optional
            The selection made from this ranking.

        Returns
        -------
        str
            The header and one row per candidate, best first.
        """
        buf = io.StringIO(newline="")
        w = csv.writer(buf)
        header = ["rank", "channel", "name", "J", "JN_percent", "candidate_index"]
        chosen = notes = None
        if selection is not None:
            chosen = set(int(i) for i in selection.indices)
            notes = selection.notes()
            header += ["selected", "note"]
        w.writerow(header)
        for row in self.table:
            cells = [row.rank, row.channel, row.name, repr(row.J), repr(row.JN), row.index]
            if chosen is not None:
                cells += [int(row.index in chosen), notes.get(row.index, "")]
            w.writerow(cells)
        return buf.getvalue()

    def to_csv(self, path: str | os.PathLike, selection=None) -> None:
        """Write :meth:`csv_text` to ``path`` (atomic: a temporary file, then a rename).

        Parameters
        ----------
        path : path
            The CSV file.
        selection : FeatureSelection, optional
            As for :meth:`csv_text`.
        """
        from gearnet.utils.atomic import atomic_text

        with atomic_text(path, overwrite=True, newline="") as fh:
            fh.write(self.csv_text(selection))


def _jn_percent(J: np.ndarray) -> np.ndarray:
    inf = np.isinf(J)
    if inf.any():
        log.warning("%d feature(s) have infinite Fisher score (zero within-class spread); "
                    "JN shares 100%% among them", int(inf.sum()))
        return np.where(inf, 100.0 / inf.sum(), 0.0)
    total = J.sum()
    if total == 0:
        return np.zeros_like(J)
    return 100.0 * J / total


def rank_features(
    F: np.ndarray,
    y: np.ndarray,
    names: Sequence[str] | None = None,
    channels: Sequence[str] | None = None,
    criterion: str = "pairwise",
) -> FisherRanking:
    """Rank the candidates of ``F`` by the Fisher criterion.

    ``F`` is [n, channels, indicators] (as :func:`compute_split_features` returns) or
    [n, channels * indicators] (channel-major).  ``names`` default to :data:`INDICATORS`,
    ``channels`` to ``"0", "1", ...``.  ``y`` are the (possibly merged) training labels.
    """
    F = np.asarray(F, dtype=np.float64)
    names = tuple(INDICATORS if names is None else names)
    if F.ndim == 3:
        if F.shape[2] != len(names):
            raise ValueError(f"F has {F.shape[2]} indicators per channel but {len(names)} names were given")
        n_ch = F.shape[1]
        F = F.reshape(F.shape[0], -1)
    elif F.ndim == 2:
        if F.shape[1] % len(names):
            raise ValueError(f"F has {F.shape[1]} columns, not a multiple of the {len(names)} indicator names")
        n_ch = F.shape[1] // len(names)
    else:
        raise ValueError(f"F must be [n, channels, indicators] or [n, candidates], got shape {F.shape}")
    channels = tuple(str(c) for c in range(n_ch)) if channels is None else tuple(channels)
    if len(channels) != n_ch:
        raise ValueError(f"F has {n_ch} channel(s) but channels={list(channels)} has {len(channels)}")
    J = fisher_scores(F, y, criterion)
    order = np.argsort(-J, kind="stable")
    return FisherRanking(criterion=criterion, names=names, channels=channels, scores=J,
                         jn_percent=_jn_percent(J), order=order)


def plot_ranking(ranking: FisherRanking, top: int | None = None):
    """Bar chart of JN % in rank order (a ``matplotlib.figure.Figure``, for TensorBoard ``add_figure``)."""
    from matplotlib.figure import Figure

    rows = ranking.table if top is None else ranking.top(top)
    multi = len(ranking.channels) > 1
    labels = [f"{r.channel}:{r.name}" if multi else r.name for r in rows]
    fig = Figure(figsize=(max(4.0, 0.45 * len(rows) + 1.5), 3.5), layout="constrained")
    ax = fig.add_subplot()
    bars = ax.bar(range(len(rows)), [r.JN for r in rows], color="tab:blue")
    for bar, r in zip(bars, rows, strict=True):
        if np.isinf(r.J):
            bar.set_color("tab:red")
    ax.set_xticks(range(len(rows)), labels, rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("JN (%)")
    ax.set_title(f"Fisher ranking ({ranking.criterion}); red: infinite J")
    return fig
