"""Tidy tree layout (Reingold & Tilford 1981) for binary trees, in O(n).

The rules, those of a textbook drawing of a BST: nodes of one depth are at least one unit apart
(``y`` = depth); a node with two children is centred over them, pushed as close together as the
subtrees' contours allow; a single child sits half a unit to its side (left children left, right
children right). A subtree may reach past an ancestor's x on a zig-zag path, as in
Reingold–Tilford: forcing sorted x order too would double the width at every level.

Contours are kept deepest level first with a lazy offset, so merging two subtrees costs
O(the shorter one's height): O(n) in all.
"""

from __future__ import annotations

from typing import Any

from cgvr.bst.tree import BST, TreeNode, postorder_nodes

#: Least distance between the centres of two nodes on one level.
MIN_SEP = 1.0
#: How far a lone child sits from under its parent.
SINGLE_OFFSET = 0.5


class _Contour:
    """Per-depth x of a subtree's left or right edge, deepest first: value = items[i] + shift."""

    __slots__ = ("items", "shift")

    def __init__(self) -> None:
        self.items: list[float] = [0.0]
        self.shift = 0.0

    def at_depth(self, d: int) -> float:
        return self.items[len(self.items) - 1 - d] + self.shift


def _separation(lrc: _Contour, rlc: _Contour) -> float:
    """Distance between the two children so that no level overlaps (at least MIN_SEP)."""
    common = min(len(lrc.items), len(rlc.items))
    li, ri = lrc.items, rlc.items
    nl, nr = len(li) - 1, len(ri) - 1
    worst = float("-inf")
    for d in range(common):
        gap = (li[nl - d] + lrc.shift) - (ri[nr - d] + rlc.shift)
        if gap > worst:
            worst = gap
    return max(MIN_SEP, MIN_SEP + worst)


def _merge(top: _Contour, top_dx: float, deep: _Contour, deep_dx: float) -> _Contour:
    """The contour whose first len(top) depths are ``top`` (moved by top_dx), then ``deep``'s."""
    if len(top.items) >= len(deep.items):
        top.shift += top_dx
        return top
    deep.shift += deep_dx
    n = len(deep.items)
    for d in range(len(top.items)):
        deep.items[n - 1 - d] = top.at_depth(d) + top_dx - deep.shift
    return deep


def layout_ids(root: TreeNode | None) -> dict[int, tuple[float, float]]:
    """``{node id: (x, y)}``: x in units of MIN_SEP (leftmost node at 0), y = depth."""
    if root is None:
        return {}
    offset: dict[int, float] = {}
    contours: dict[int, tuple[_Contour, _Contour]] = {}
    for n in postorder_nodes(root):
        left = contours.pop(n.left.id) if n.left is not None else None
        right = contours.pop(n.right.id) if n.right is not None else None
        if left is None and right is None:
            lc, rc = _Contour(), _Contour()
        elif right is None or left is None:
            c = n.left if right is None else n.right
            assert c is not None
            if right is None:
                dx = -SINGLE_OFFSET
                lc, rc = left  # type: ignore[misc]
            else:
                dx = SINGLE_OFFSET
                lc, rc = right
            offset[c.id] = dx
            lc.shift += dx
            rc.shift += dx
            lc.items.append(-lc.shift)
            rc.items.append(-rc.shift)
        else:
            assert n.left is not None and n.right is not None
            half = _separation(left[1], right[0]) / 2
            offset[n.left.id] = -half
            offset[n.right.id] = half
            lc = _merge(left[0], -half, right[0], half)
            rc = _merge(right[1], half, left[1], -half)
            lc.items.append(-lc.shift)
            rc.items.append(-rc.shift)
        contours[n.id] = (lc, rc)
    lc_root = contours[root.id][0]
    return _place(root, -min(v + lc_root.shift for v in lc_root.items), offset)


def _place(root: TreeNode, x0: float, offset: dict[int, float]) -> dict[int, tuple[float, float]]:
    """Absolute positions, preorder: the root at ``x0``, each child at its parent's x plus its
    ``offset`` (by node id), y = depth."""
    pos: dict[int, tuple[float, float]] = {}
    todo: list[tuple[TreeNode, float, int]] = [(root, x0, 0)]
    while todo:
        n, x, y = todo.pop()
        pos[n.id] = (x, float(y))
        for c in (n.left, n.right):
            if c is not None:
                todo.append((c, x + offset[c.id], y + 1))
    return pos


def layout(tree: BST | TreeNode | None) -> dict[int, tuple[float, float]]:
    """``{key: (x, y)}`` of a tree (keys of a BST are unique): the issue's public layout."""
    root = tree.snapshot() if isinstance(tree, BST) else tree
    by_id = layout_ids(root)
    return {n.key: by_id[n.id] for n in postorder_nodes(root)}


def layout_naive(root: TreeNode | None) -> dict[int, tuple[float, float]]:
    """The same layout computed the plain way, copying whole contours: O(n · height).

    The benchmark's anchor (what a straightforward implementation costs on a degenerate tree).
    """
    if root is None:
        return {}
    offset: dict[int, float] = {}
    cont: dict[int, tuple[list[float], list[float]]] = {}
    for n in postorder_nodes(root):
        if n.left is not None and n.right is not None:
            ll, lr = cont.pop(n.left.id)
            rl, rr = cont.pop(n.right.id)
            worst = max(a - b for a, b in zip(lr, rl, strict=False))
            half = max(MIN_SEP, MIN_SEP + worst) / 2
            offset[n.left.id], offset[n.right.id] = -half, half
            lc = [x - half for x in ll] + [x + half for x in rl[len(ll) :]]
            rc = [x + half for x in rr] + [x - half for x in lr[len(rr) :]]
        elif n.left is not None or n.right is not None:
            c = n.left if n.left is not None else n.right
            assert c is not None
            cl, cr = cont.pop(c.id)
            dx = -SINGLE_OFFSET if c is n.left else SINGLE_OFFSET
            offset[c.id] = dx
            lc, rc = [x + dx for x in cl], [x + dx for x in cr]
        else:
            lc, rc = [], []
        cont[n.id] = ([0.0, *lc], [0.0, *rc])
    return _place(root, -min(cont[root.id][0]), offset)


def extent(pos: dict[Any, tuple[float, float]]) -> tuple[float, float]:
    """(width, height) of a layout in units."""
    if not pos:
        return (0.0, 0.0)
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    return (max(xs) - min(xs), max(ys) - min(ys))


__all__ = ["MIN_SEP", "SINGLE_OFFSET", "extent", "layout", "layout_ids", "layout_naive"]
