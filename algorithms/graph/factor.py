"""Sparse symmetric factorisation with a reusable symbolic analysis (QDLDL's LDLᵀ with AMD ordering).

The pattern of a pose graph's normal equations never changes between iterations, so the ordering and
elimination tree are computed once and each iteration only refactors the values.
"""

from __future__ import annotations

import numpy as np
import qdldl
from numpy.typing import NDArray
from scipy import sparse

from smokenav.core.errors import SmokenavError


class SymmetricFactor:
    """LDLᵀ of a sequence of matrices that share one sparsity pattern."""

    def __init__(self) -> None:
        self._solver: qdldl.Solver | None = None
        self._indptr: NDArray[np.int32] | None = None
        self._indices: NDArray[np.int32] | None = None

    def solve(self, h: sparse.csc_matrix, rhs: NDArray[np.float64]) -> NDArray[np.float64]:
        same = (self._solver is not None and self._indptr is not None and self._indices is not None
                and np.array_equal(self._indptr, h.indptr) and np.array_equal(self._indices, h.indices))
        try:
            if same:
                assert self._solver is not None
                self._solver.update(h)
            else:
                self._solver = qdldl.Solver(h)
                self._indptr, self._indices = h.indptr.copy(), h.indices.copy()
        except ValueError as exc:  # QDLDL reports a zero pivot this way
            self._solver = None
            raise SmokenavError(f"pose graph: the normal equations are singular ({exc}); is every vertex "
                                "connected to the fixed one?") from None
        out = np.asarray(self._solver.solve(rhs), dtype=np.float64)
        if not np.all(np.isfinite(out)):
            raise SmokenavError("pose graph: the linear system has no finite solution (singular normal equations)")
        return out
