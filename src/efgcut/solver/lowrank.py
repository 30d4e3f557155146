"""Solves with a factorised matrix plus a low-rank update, by the Woodbury identity.

Contact adds N_A^T G N_A to the stiffness, where N_A has two rows per active contact point. With
K factorised once, (K + N^T G N)^-1 r = y - Z (I + G N Z)^-1 G N y, y = K^-1 r, Z = K^-1 N^T:
one back-substitution per Newton iteration and a small dense solve, instead of a factorisation.
Columns of Z are computed on demand, once per factorisation.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .linear import Factorization


class LowRankSolver:
    """K^-1 with a low-rank update, for a fixed set of candidate rows N (m x n)."""

    def __init__(self, factor: Factorization, rows: sp.csr_matrix):
        self.factor = factor
        self.rows = rows.tocsr()
        self._Z = np.zeros((rows.shape[1], rows.shape[0]))
        self._have = np.zeros(rows.shape[0], bool)
        self.n_solves = 0

    def _columns(self, idx: np.ndarray) -> np.ndarray:
        missing = idx[~self._have[idx]]
        if missing.size:
            rhs = self.rows[missing].toarray().T
            self._Z[:, missing] = np.asarray(self.factor.solve(np.asfortranarray(rhs))).reshape(len(rhs), -1)
            self._have[missing] = True
            self.n_solves += 1
        return self._Z[:, idx]

    def solve(self, r: np.ndarray, idx: np.ndarray | None = None, G: np.ndarray | None = None) -> np.ndarray:
        """(K + N[idx]^T G N[idx])^-1 r; G is a dense (len(idx), len(idx)) matrix."""
        y = np.asarray(self.factor.solve(r)).ravel()
        self.n_solves += 1
        if idx is None or len(idx) == 0:
            return y
        Z = self._columns(np.asarray(idx))
        N = self.rows[idx]
        S = N @ Z
        M = np.eye(len(idx)) + G @ S
        w = np.linalg.solve(M, G @ (N @ y))
        return y - Z @ w
