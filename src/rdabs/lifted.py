"""A matrix lifted from a bisimulation quotient and never formed (docs/method.md#class-level-readers).

A pair matrix of a bisimulation quotient (the metric ``d_q`` ``(n_q, n_q)``) lifts to the model as
``d[x, y] = d_q[c(x), c(y)]`` with ``c = choice_class`` ``(n,)``, and a state matrix (``rho``,
``D_H``) as ``M[s, u] = M_q[c(s), c(u)]`` with ``c = state_class`` ``(S,)``
(docs/method.md#quotient-lifting). :class:`LiftedMatrix` holds ``M_q`` and ``c`` and answers the
reads the planning certificate and the baselines make (columns, row blocks, entries, the largest
class-pair excess) with the same values the ``(n, n)`` lift would give, in memory that grows with
``n_q^2 + n``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LiftedMatrix"]


class LiftedMatrix:
    """``M[x, y] = M_q[labels[x], labels[y]]``, shape ``(n, n)``, for ``M_q`` ``(m, m)`` and
    ``labels`` ``(n,)`` onto ``0..m-1`` (every class has a member: checked).

    Reads (each the same float64 values as indexing the formed lift):

    * :meth:`columns` ``M[:, cols]`` ``(n, len(cols))``; :meth:`rows` ``M[i0:i1][:, cols]``;
      :meth:`pairs` ``M[rows, cols]`` (elementwise); :meth:`toarray` the whole lift (tests, small n);
    * :meth:`class_extrema` the per-class maximum and minimum of a vector ``(n,)``, by which the
      largest ``|b(x) - b(y)| - M(x, y)`` over all ``n^2`` pairs is a maximum over the ``m^2``
      class pairs (docs/method.md#class-level-readers);
    * :meth:`max`, :meth:`is_symmetric`, :attr:`quotient` (``M_q``), :attr:`labels`.
    """

    def __init__(self, M_q, labels):
        M_q = np.ascontiguousarray(M_q, dtype=np.float64)
        labels = np.ascontiguousarray(labels, dtype=np.int64)
        if M_q.ndim != 2 or M_q.shape[0] != M_q.shape[1]:
            raise ValueError(f"LiftedMatrix: the quotient matrix must be square (m, m), got shape {M_q.shape}")
        m = M_q.shape[0]
        if labels.ndim != 1:
            raise ValueError(f"LiftedMatrix: labels must be 1-D (n,), got shape {labels.shape}")
        if labels.size and (labels.min() < 0 or labels.max() >= m):
            raise ValueError(f"LiftedMatrix: labels must lie in 0..{m - 1}")
        counts = np.bincount(labels, minlength=m)
        if m and counts.min() == 0:
            raise ValueError(f"LiftedMatrix: class {int(np.argmin(counts))} of {m} has no member")
        self.quotient = M_q
        self.labels = labels
        self.counts = counts
        self._order = None

    @property
    def shape(self) -> tuple[int, int]:
        return (self.labels.size, self.labels.size)

    @property
    def ndim(self) -> int:
        return 2

    @property
    def n_classes(self) -> int:
        return self.quotient.shape[0]

    def columns(self, cols) -> np.ndarray:
        """``M[:, cols]`` ``(n, len(cols))``."""
        return self.quotient[:, self.labels[np.asarray(cols, dtype=np.int64)]][self.labels]

    def rows(self, i0: int, i1: int, cols=None) -> np.ndarray:
        """``M[i0:i1][:, cols]`` (``cols`` None: every column), ``(i1 - i0, len(cols))``."""
        c = self.labels if cols is None else self.labels[np.asarray(cols, dtype=np.int64)]
        return self.quotient[self.labels[i0:i1]][:, c]

    def pairs(self, rows, cols) -> np.ndarray:
        """``M[rows[k], cols[k]]`` for index arrays of one shape."""
        return self.quotient[
            self.labels[np.asarray(rows, dtype=np.int64)], self.labels[np.asarray(cols, dtype=np.int64)]
        ]

    def toarray(self) -> np.ndarray:
        """The lift ``(n, n)``, formed."""
        return self.quotient[np.ix_(self.labels, self.labels)]

    def max(self) -> float:
        """``max_{x,y} M[x, y]`` (every class has a member, so it is ``M_q``'s maximum)."""
        return float(self.quotient.max()) if self.quotient.size else 0.0

    def is_symmetric(self) -> bool:
        """Whether the lift is exactly symmetric (iff ``M_q`` is: every class has a member)."""
        return bool(np.array_equal(self.quotient, self.quotient.T))

    def class_extrema(self, v) -> tuple[np.ndarray, np.ndarray]:
        """``(max_{x: labels[x] = I} v(x), min_{x: labels[x] = I} v(x))`` per class ``I``, ``(m,)`` each,
        for ``v`` ``(n,)``."""
        if self._order is None:
            order = np.argsort(self.labels, kind="stable")
            starts = np.zeros(self.n_classes, dtype=np.int64)
            np.cumsum(self.counts[:-1], out=starts[1:])
            self._order = (order, starts)
        order, starts = self._order
        w = np.asarray(v, dtype=np.float64)[order]
        return np.maximum.reduceat(w, starts), np.minimum.reduceat(w, starts)
