"""Sparse LU of the packing's pencil in a nested-dissection order of its grains.

SuperLU's own orderings fill 3-D contact networks badly; on the 5 000-grain cup (30 k DOF)
METIS nested dissection of the contact graph gives 11.8 M factor entries and 1.9 s, recursive
coordinate bisection 22 M and 4.7 s, MMD on AᵀA + A 16 M and 4.3 s (one thread). The grains are
ordered, then their DOFs (`dof_ordering`); `factor` runs SuperLU in that order with one BLAS
thread and returns a `PermutedLU` that solves in the original order.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from simulators.dem.blas_threads import single_thread_blas

try:
    import pymetis
except ImportError:  # the optional [dem] extra; bisection instead
    pymetis = None

__all__ = ["dof_ordering", "grain_ordering", "factor", "PermutedLU", "metis_order",
           "bisection_order"]


def grain_ordering(pairs, positions, grains=None):
    """The `grains` (default all) in nested-dissection order of the contact graph of `pairs`
    (k, 2): METIS when installed, else recursive bisection of the `positions`."""
    n = len(positions)
    pairs = np.asarray(pairs, int).reshape(-1, 2)
    G = sp.csr_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    G = (G + G.T).tocsr()
    G.sum_duplicates()
    grains = np.arange(n) if grains is None else grains
    if pymetis is not None:
        return metis_order(G, grains)
    return bisection_order(G, positions, grains)


def dof_ordering(packing, active):
    """Permutation of the `active` DOFs (6 per grain): grains in nested-dissection order of the
    contact graph (`grain_ordering`), then their DOFs."""
    n = packing.n_particles
    order = grain_ordering(packing.contacts.pairs, packing.positions, np.unique(active // 6))
    rank = np.full(n, n, int)
    rank[order] = np.arange(len(order))
    return np.lexsort((active, rank[active // 6]))


def factor(A, perm):
    """SuperLU of P A Pᵀ (`perm` from `dof_ordering`; symmetric mode, one BLAS thread)."""
    Ap = A[perm][:, perm].tocsc()
    with single_thread_blas():
        lu = spla.splu(Ap, permc_spec="NATURAL", diag_pivot_thresh=0.01,
                       options={"SymmetricMode": True})
    return PermutedLU(lu, perm, np.iscomplexobj(Ap.data))


def metis_order(G, grains):
    """METIS nested dissection of the contact graph restricted to `grains`."""
    if pymetis is None:
        raise ImportError("pymetis is not installed")
    sub = G[grains][:, grains].tocsr()
    sub.setdiag(0)
    sub.eliminate_zeros()
    adj = pymetis.CSRAdjacency(sub.indptr.astype(np.int32), sub.indices.astype(np.int32))
    perm, _ = pymetis.nested_dissection(adj)
    return grains[np.asarray(perm, int)]


def bisection_order(G, pos, grains):
    """Recursive bisection along the longest axis; grains touching across a cut go last."""
    n = G.shape[0]
    stack = [(grains, 0)]
    out = []
    while stack:                # iterative post-order: (subset, state)
        S, state = stack.pop()
        if state == 1 or len(S) <= 64:      # a separator (after both halves), or a leaf
            out.append(S)
            continue
        P = pos[S]
        ax = int(np.argmax(P.max(axis=0) - P.min(axis=0)))
        o = np.argsort(P[:, ax], kind="stable")
        h = len(S) // 2
        left, right = S[o[:h]], S[o[h:]]
        in_right = np.zeros(n, bool)
        in_right[right] = True
        sub = G[left]
        touches = np.zeros(len(left), bool)
        rows = np.repeat(np.arange(len(left)), np.diff(sub.indptr))
        touches[np.unique(rows[in_right[sub.indices]])] = True
        sep, left = left[touches], left[~touches]
        stack.append((sep, 1))
        stack.append((right, 0))
        stack.append((left, 0))
    return np.concatenate(out) if out else np.zeros(0, int)


class PermutedLU:
    """An LU of P A Pᵀ that solves A x = b (real or complex b; x real only for real A and b)."""

    def __init__(self, lu, perm, is_complex=None):
        self.lu = lu
        self.perm = perm
        # L and U are copies made on access (0.2 s at 30 k DOF): not for every factorisation
        self.complex = np.iscomplexobj(lu.L.data) if is_complex is None else bool(is_complex)

    @property
    def nnz(self):
        """Entries of L + U (the fill)."""
        return self.lu.L.nnz + self.lu.U.nnz

    def solve(self, b):
        b = np.asarray(b)
        bp = b[self.perm]
        with single_thread_blas():
            if self.complex:
                y = self.lu.solve(np.ascontiguousarray(bp, dtype=complex))
            elif np.iscomplexobj(bp):
                y = self.lu.solve(np.ascontiguousarray(bp.real)) \
                    + 1j * self.lu.solve(np.ascontiguousarray(bp.imag))
            else:
                y = self.lu.solve(np.ascontiguousarray(bp, dtype=float))
        x = np.empty_like(y)
        x[self.perm] = y
        return x
