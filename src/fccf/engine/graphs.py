"""Two graph algorithms on a sparsity pattern, for the block-triangular form of Φ_q
(:class:`fccf.engine.kinematics.FrameFactor`): a maximum bipartite matching of equations to
coordinates and the strongly connected components of a directed graph.

``scipy.sparse.csgraph`` has both, but importing it loads ``scipy.sparse.linalg`` (~0.2 s, more
than a whole gait job's kinematics); the patterns here are small (4 coordinates per body), so
plain augmenting paths and Tarjan's algorithm are instant. ``tests/test_graphs.py`` checks both
against ``scipy.sparse.csgraph``.

Array conventions: a pattern is given by its entries ``rows: (nnz,)``, ``cols: (nnz,)`` (int),
of an ``n × n`` matrix; a graph by its edges ``src → dst``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["maximum_matching", "strong_components"]


def _adjacency(src: np.ndarray, dst: np.ndarray, n: int) -> list[list[int]]:
    adj: list[list[int]] = [[] for _ in range(n)]
    for a, b in zip(np.asarray(src).tolist(), np.asarray(dst).tolist(), strict=True):
        adj[a].append(b)
    return adj


def maximum_matching(rows: np.ndarray, cols: np.ndarray, n: int) -> np.ndarray:
    """A maximum matching of the rows of an ``n × n`` pattern to its columns.

    Args:
        rows: row index of each entry, ``(nnz,)``.
        cols: column index of each entry, ``(nnz,)``.
        n: the pattern's size.

    Returns:
        ``match: (n,)``, the column matched to each row, −1 for an unmatched row (a structurally
        singular pattern has one). Greedy first, then one breadth-first augmenting-path search
        per unmatched row (Kuhn's method).
    """
    adj = _adjacency(rows, cols, n)
    col_of_row = [-1] * n
    row_of_col = [-1] * n
    for r in range(n):
        for c in adj[r]:
            if row_of_col[c] < 0:
                col_of_row[r], row_of_col[c] = c, r
                break
    for root in range(n):
        if col_of_row[root] >= 0:
            continue
        prev: dict[int, int] = {}  # column -> the row it was reached from
        queue, head, end = [root], 0, -1
        while head < len(queue) and end < 0:
            u = queue[head]
            head += 1
            for c in adj[u]:
                if c in prev:
                    continue
                prev[c] = u
                if row_of_col[c] < 0:
                    end = c
                    break
                queue.append(row_of_col[c])
        c = end
        while c >= 0:  # flip the alternating path root ... -> end
            u = prev[c]
            c_next = col_of_row[u]
            col_of_row[u], row_of_col[c] = c, u
            c = c_next
    return np.array(col_of_row, dtype=int)


def strong_components(src: np.ndarray, dst: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    """The strongly connected components of the directed graph ``src[e] → dst[e]`` on ``n``
    nodes (Tarjan's algorithm, iterative).

    Args:
        src: tail node of each edge, ``(n_edges,)``.
        dst: head node of each edge, ``(n_edges,)``.
        n: number of nodes.

    Returns:
        ``(n_components, label)`` with ``label: (n,)`` the component of each node, numbered
        ``0 .. n_components - 1``.
    """
    adj = _adjacency(src, dst, n)
    index = [-1] * n
    low = [0] * n
    on_stack = [False] * n
    label = [-1] * n
    stack: list[int] = []
    counter = n_comp = 0
    for start in range(n):
        if index[start] >= 0:
            continue
        work = [(start, 0)]
        while work:
            v, i = work.pop()
            if i == 0:
                index[v] = low[v] = counter
                counter += 1
                stack.append(v)
                on_stack[v] = True
            recurse = False
            while i < len(adj[v]):
                w = adj[v][i]
                i += 1
                if index[w] < 0:
                    work.append((v, i))
                    work.append((w, 0))
                    recurse = True
                    break
                if on_stack[w]:
                    low[v] = min(low[v], index[w])
            if recurse:
                continue
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on_stack[w] = False
                    label[w] = n_comp
                    if w == v:
                        break
                n_comp += 1
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return n_comp, np.array(label, dtype=int)
