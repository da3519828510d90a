"""Disjoint sets (union-find) over nodes 0..n-1: the clusters of touching discs, the cycles of a contact graph."""

from __future__ import annotations


class DisjointSets:
    """Sets of the nodes 0..n-1, merged by :meth:`join`; no path compression (n is a few dozen)."""

    def __init__(self, n: int) -> None:
        self.parent = list(range(n))

    def root(self, a: int) -> int:
        """The representative of a's set."""
        while self.parent[a] != a:
            a = self.parent[a]
        return a

    def join(self, a: int, b: int) -> bool:
        """Merge the sets of a and b (a's root under b's); False if they were one already (the edge closes a cycle)."""
        a, b = self.root(a), self.root(b)
        self.parent[a] = b
        return a != b
