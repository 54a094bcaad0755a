"""The matching and strong components of :mod:`fccf.engine.graphs` against
``scipy.sparse.csgraph`` (an independent implementation) on random patterns, and on a
hand-drawn case.

Hand case (4 × 4, entries x)::

        c0 c1 c2 c3
    r0   x  x  .  .        greedy gives r0-c0, r1-c1, r2-c2 and leaves r3 (only c0) unmatched;
    r1   x  x  .  .        no augmenting path exists for r3 (c0 belongs to r0, whose other
    r2   .  .  x  x        column c1 belongs to r1, whose columns are c0, c1): maximum = 3.
    r3   x  .  .  .
"""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, maximum_bipartite_matching

from fccf.engine.graphs import maximum_matching, strong_components


def test_hand_drawn_matching():
    rows = np.array([0, 0, 1, 1, 2, 2, 3])
    cols = np.array([0, 1, 0, 1, 2, 3, 0])
    match = maximum_matching(rows, cols, 4)
    assert (match >= 0).sum() == 3
    assert match[2] in (2, 3)


def test_augmenting_path_found():
    """r0: c0 c1, r1: c0 — greedy takes r0-c0; the augmenting path r1-c0-r0-c1 gives both."""
    match = maximum_matching(np.array([0, 0, 1]), np.array([0, 1, 0]), 2)
    np.testing.assert_array_equal(match, [1, 0])


@pytest.mark.parametrize("seed", range(40))
def test_same_as_scipy(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 60))
    nnz = int(rng.integers(n, 4 * n))
    rows, cols = rng.integers(0, n, nnz), rng.integers(0, n, nnz)
    if seed % 2:  # a structurally non-singular pattern: add the diagonal of a permutation
        rows = np.r_[rows, np.arange(n)]
        cols = np.r_[cols, rng.permutation(n)]
    key = np.unique(rows * n + cols)
    rows, cols = key // n, key % n
    pattern = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n))
    match = maximum_matching(rows, cols, n)
    ref = maximum_bipartite_matching(pattern, perm_type="column")
    assert (match >= 0).sum() == (ref >= 0).sum()
    ok = match >= 0
    assert len(set(match[ok].tolist())) == ok.sum()            # each column used once
    assert pattern[np.flatnonzero(ok), match[ok]].all()          # along entries of the pattern
    n_c, label = strong_components(rows, cols, n)
    n_ref, ref_label = connected_components(pattern, directed=True, connection="strong")
    assert n_c == n_ref
    # the same partition: labels correspond one to one
    pairs = set(zip(label.tolist(), ref_label.tolist(), strict=True))
    assert len(pairs) == n_c
    assert sorted(set(label.tolist())) == list(range(n_c))
