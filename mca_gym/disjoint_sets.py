"""Disjoint sets (union-find) over nodes 0..n-1: the clusters of touching discs, the cycles of a contact graph."""

from __future__ import annotations


class DisjointSets:
    """Sets of the nodes 0..n-1, merged by :meth:`join` or :meth:`relate`; no path compression (n is a few dozen).

    Each node also keeps its parity relative to its parent, so a set carries a two-colouring of its
    nodes: :meth:`relate` records whether two nodes have different colours, and reports a relation
    that contradicts the earlier ones (the edge closes an odd cycle). :meth:`join` relates two
    nodes as equal.
    """

    def __init__(self, n: int) -> None:
        self.parent = list(range(n))
        self.parity = [False] * n

    def root(self, a: int) -> int:
        """The representative of a's set."""
        return self._climb(a)[0]

    def join(self, a: int, b: int) -> bool:
        """Merge the sets of a and b (a's root under b's); False if they were one already (the edge closes a cycle)."""
        (ra, pa), (rb, pb) = self._climb(a), self._climb(b)
        if ra == rb:
            return False
        self.parent[ra], self.parity[ra] = rb, pa ^ pb
        return True

    def relate(self, a: int, b: int, different: bool) -> bool:
        """Record that a and b have different colours (or the same); False if that contradicts the relations so far."""
        (ra, pa), (rb, pb) = self._climb(a), self._climb(b)
        if ra == rb:
            return (pa ^ pb) == different
        self.parent[ra], self.parity[ra] = rb, pa ^ pb ^ different
        return True

    def _climb(self, a: int) -> tuple[int, bool]:
        """(root of a, parity of a relative to that root)."""
        odd = False
        while self.parent[a] != a:
            odd ^= self.parity[a]
            a = self.parent[a]
        return a, odd
