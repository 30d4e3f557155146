"""Solves with a factorised matrix plus low-rank updates, by the Woodbury identity.

A cutting run changes its stiffness in two low-rank ways between factorisations:
- contact adds N_A^T G N_A, where N_A has two rows per active contact point (changes every Newton
  iteration);
- damage changes the stiffness at a few integration points per failure check: w B~^T dD B per
  point, which is sum_k g_k u_k v_k^T with u_k = B~^T q_k, v_k = B^T q_k for the eigenpairs
  (lambda_k, q_k) of dD and g_k = w lambda_k (at most 3 terms per point).

With A factorised once,

    (A + U C V^T)^-1 r = y - Z (I + C V^T Z)^-1 C V^T y,   y = A^-1 r,  Z = A^-1 U,

so a Newton iteration costs one back-substitution and a small dense solve, and a failure check a
back-substitution with a few extra columns (computed together with the next right-hand side),
instead of a factorisation. Columns of Z for contact rows are computed on demand, once per
factorisation; damage columns are appended until `max_rank` is reached, after which the caller
refactorises. The dense system is solved by block elimination with the damage block's LU kept.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from .linear import Factorization

_tokens = itertools.count(1)


class _Shared:
    """What every solver derived from one factorisation shares: the factor, the contact columns,
    the buffer of damage columns and the solve counter."""

    def __init__(self, factor: Factorization, rows: sp.csr_matrix, max_rank: int):
        self.factor = factor
        self.rows = rows.tocsr()
        n = rows.shape[1]
        self.Zc = np.zeros((n, rows.shape[0]), order="F")
        self.have = np.zeros(rows.shape[0], bool)
        self.Zd = np.zeros((n, max_rank), order="F")
        # which update wrote each damage column: a solver only reads columns that are its own
        self.owner = np.zeros(max_rank, np.int64)
        self.max_rank = max_rank
        self.n_solves = 0

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        self.n_solves += 1
        b = np.asfortranarray(rhs)
        return np.asarray(self.factor.solve(b)).reshape(b.shape)


class LowRankSolver:
    """(A + U diag(g) V^T + N[idx]^T G N[idx])^-1 for a factorised A, candidate contact rows N
    (m x n) and damage terms U, g, V accumulated by `updated`."""

    def __init__(self, factor: Factorization, rows: sp.csr_matrix, max_rank: int = 0):
        self._s = _Shared(factor, rows, max_rank)
        n = rows.shape[1]
        self.U = sp.csc_matrix((n, 0))
        self.V = sp.csc_matrix((n, 0))
        self.g = np.zeros(0)
        self._tokens = np.zeros(0, np.int64)
        self._done = 0  # damage columns of Z computed (the rest are pending)
        self._S = np.zeros((0, 0))  # V^T Z over the computed columns
        self._lu = None

    @property
    def n_solves(self) -> int:
        """Back-substitutions on the factorisation so far (a multi-column solve counts once)."""
        return self._s.n_solves

    @property
    def rank(self) -> int:
        """Number of damage terms on top of the factorisation."""
        return len(self.g)

    def updated(
        self, U: sp.spmatrix, V: sp.spmatrix, g: np.ndarray, max_new: int | None = None
    ) -> LowRankSolver | None:
        """A solver for the matrix plus U diag(g) V^T (n x k each), sharing this one's
        factorisation; None when the total rank would exceed max_rank or k exceeds max_new
        (refactorise instead)."""
        k = len(g)
        if self.rank + k > self._s.max_rank or (max_new is not None and k > max_new):
            return None
        new = object.__new__(LowRankSolver)
        new._s = self._s
        new.U = sp.hstack([self.U, sp.csc_matrix(U)], format="csc")
        new.V = sp.hstack([self.V, sp.csc_matrix(V)], format="csc")
        new.g = np.concatenate([self.g, np.asarray(g, float)])
        token = next(_tokens)
        new._tokens = np.concatenate([self._tokens, np.full(k, token)])
        # columns another update overwrote are found (and recomputed) at the next solve
        new._done, new._S, new._lu = self._done, self._S, self._lu
        return new

    def _own_columns(self) -> bool:
        return bool(np.array_equal(self._s.owner[: self._done], self._tokens[: self._done]))

    def _first_solve(self, rhs: np.ndarray, contact_idx: np.ndarray) -> np.ndarray:
        """A^-1 rhs, computing in the same back-substitution the pending damage columns and the
        missing contact columns."""
        s = self._s
        if not self._own_columns():  # another update overwrote them (after a cutback): recompute
            self._done, self._S, self._lu = 0, np.zeros((0, 0)), None
        pending = np.arange(self._done, self.rank)
        missing = contact_idx[~s.have[contact_idx]] if contact_idx.size else contact_idx
        if pending.size == 0 and missing.size == 0:
            return s.solve(rhs)
        parts = [rhs.reshape(len(rhs), -1)]
        if pending.size:
            parts.append(self.U[:, pending].toarray())
        if missing.size:
            parts.append(s.rows[missing].toarray().T)
        X = s.solve(np.hstack(parts))
        n_r = parts[0].shape[1]
        if missing.size:
            s.Zc[:, missing] = X[:, n_r + pending.size :]
            s.have[missing] = True
        if pending.size:
            s.Zd[:, pending] = X[:, n_r : n_r + pending.size]
            s.owner[pending] = self._tokens[pending]
            self._extend_capacitance()
        return X[:, :n_r].reshape(rhs.shape)

    def _extend_capacitance(self) -> None:
        """V^T Z and the LU of I + diag(g) V^T Z, extended from the computed columns to all."""
        R = self.rank
        Z = self._s.Zd[:, :R]
        d = self._done
        S = np.empty((R, R))
        S[:d, :d] = self._S
        S[:, d:] = _rows_times(self.V.T.tocsr(), Z[:, d:])
        S[d:, :d] = _rows_times(self.V[:, d:].T.tocsr(), Z[:, :d])
        self._S, self._done = S, R
        self._lu = sla.lu_factor(np.eye(R) + self.g[:, None] * S, check_finite=False)

    def solve(self, r: np.ndarray, idx: np.ndarray | None = None, G: np.ndarray | None = None) -> np.ndarray:
        """(A + U diag(g) V^T + N[idx]^T G N[idx])^-1 r; G is a dense (len(idx), len(idx)) matrix."""
        idx = np.zeros(0, np.intp) if idx is None or G is None else np.asarray(idx, np.intp)
        y = np.asarray(self._first_solve(np.asarray(r, float), idx)).ravel()
        R = self.rank
        if R == 0 and idx.size == 0:
            return y
        s = self._s
        Zd = s.Zd[:, :R]
        VT = self.V.T.tocsr()
        if idx.size == 0:
            wd = sla.lu_solve(self._lu, self.g * (VT @ y), check_finite=False)
            return y - Zd @ wd
        N = s.rows[idx]
        b = G @ (N @ y)
        S_cc = _rows_times(N, s.Zc, idx)
        if R == 0:
            wc = np.linalg.solve(np.eye(len(idx)) + G @ S_cc, b)
            return y - _columns_times(s.Zc, idx, wc)
        # block elimination of [[I + g S_dd, g S_dc], [G S_cd, I + G S_cc]] [wd; wc] = [g a; G b]
        S_dc = _rows_times(VT, s.Zc, idx)
        S_cd = _rows_times(N, Zd)
        a = self.g * (VT @ y)
        X1 = sla.lu_solve(self._lu, self.g[:, None] * S_dc, check_finite=False)
        x1 = sla.lu_solve(self._lu, a, check_finite=False)
        GS_cd = G @ S_cd
        schur = np.eye(len(idx)) + G @ S_cc - GS_cd @ X1
        wc = np.linalg.solve(schur, b - GS_cd @ x1)
        wd = x1 - X1 @ wc
        return y - Zd @ wd - _columns_times(s.Zc, idx, wc)


def _rows_times(M: sp.csr_matrix, X: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
    """M @ X[:, cols] for a sparse M touching few rows of a tall dense X: only those rows are read
    (SciPy's sparse @ dense would first copy all of an F-ordered X)."""
    used = np.unique(M.indices)
    sub = X[used] if cols is None else X[np.ix_(used, cols)]
    return np.asarray(M[:, used] @ np.ascontiguousarray(sub))


def _columns_times(X: np.ndarray, cols: np.ndarray, w: np.ndarray) -> np.ndarray:
    """X[:, cols] @ w. X is F-ordered, so each column is contiguous and copying the few active
    ones out costs less than a product with all of X's columns (the candidate contact rows of
    the whole cut, most of them inactive at any one iteration)."""
    return X[:, cols] @ w


def eigen_terms(
    B_test: sp.csr_matrix, B: sp.csr_matrix, weights: np.ndarray, dD: np.ndarray, rtol: float = 1e-12
) -> tuple[sp.csc_matrix, sp.csc_matrix, np.ndarray]:
    """sum_p w_p B~_p^T dD_p B_p as U diag(g) V^T: rows 3p..3p+2 of B_test and B belong to point p;
    dD (n_p, 3, 3) symmetric. Eigenpairs below rtol * max |lambda| are dropped."""
    lam, Q = np.linalg.eigh(dD)
    keep = np.abs(lam) > rtol * max(float(np.abs(lam).max(initial=0.0)), np.finfo(float).tiny)
    p, k = np.nonzero(keep)
    n_terms = len(p)
    # block of the eigenvectors: column t holds q_{p,k} in rows 3p..3p+2
    rows = (3 * p[:, None] + np.arange(3)).ravel()
    cols = np.repeat(np.arange(n_terms), 3)
    vals = Q[p, :, k].ravel()
    Qb = sp.csr_matrix((vals, (rows, cols)), shape=(B.shape[0], n_terms))
    V = (B.T @ Qb).tocsc()
    U = V if B_test is B else (B_test.T @ Qb).tocsc()
    return U, V, weights[p] * lam[p, k]
