"""Strongly connected components of the graph of a command's nonterminals.

>>> components({0: [1], 1: [0, 2], 2: []})
[[2], [0, 1]]
"""

from __future__ import annotations

__all__ = ["components"]


def components(succ: dict[int, list[int]]) -> list[list[int]]:
    """Tarjan's strongly connected components, each after every component it leads to."""
    index: dict[int, int] = {}
    low: dict[int, int] = {}
    on: set[int] = set()
    stack: list[int] = []
    out: list[list[int]] = []
    for root in succ:
        if root in index:
            continue
        work = [(root, 0)]
        while work:
            x, k = work.pop()
            if k == 0:
                index[x] = low[x] = len(index)
                stack.append(x)
                on.add(x)
            if k < len(succ[x]):
                work.append((x, k + 1))
                y = succ[x][k]
                if y not in index:
                    work.append((y, 0))
                elif y in on:
                    low[x] = min(low[x], index[y])
                continue
            if low[x] == index[x]:
                comp = []
                while True:
                    y = stack.pop()
                    on.discard(y)
                    comp.append(y)
                    if y == x:
                        break
                out.append(sorted(comp))
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[x])
    return out
