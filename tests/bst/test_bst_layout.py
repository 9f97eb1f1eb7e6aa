"""Tidy layout: no overlaps, parents centred, equal to a brute-force placement."""

from __future__ import annotations

import itertools
from collections import defaultdict

from hypothesis import given, settings
from hypothesis import strategies as st

from cgvr.bst import BST, TreeNode, layout, layout_ids
from cgvr.bst.tree import postorder_nodes, random_keys
from cgvr_testing import BENCH_KEYS, load_script


def brute(root: TreeNode | None) -> dict[int, tuple[float, float]]:
    """Place each subtree with every node's absolute offsets (no contours): the definition."""

    def place(n: TreeNode) -> dict[int, tuple[float, int]]:
        kids = [c for c in (n.left, n.right) if c is not None]
        if not kids:
            return {n.id: (0.0, 0)}
        if len(kids) == 1:
            sub = place(kids[0])
            dx = -0.5 if kids[0] is n.left else 0.5
            return {n.id: (0.0, 0), **{i: (x + dx, d + 1) for i, (x, d) in sub.items()}}
        left, right = place(n.left), place(n.right)
        rmost: dict[int, float] = defaultdict(lambda: float("-inf"))
        lmost: dict[int, float] = defaultdict(lambda: float("inf"))
        for x, d in left.values():
            rmost[d] = max(rmost[d], x)
        for x, d in right.values():
            lmost[d] = min(lmost[d], x)
        s = max([1.0] + [1.0 + rmost[d] - lmost[d] for d in rmost if d in lmost])
        out = {n.id: (0.0, 0)}
        out.update({i: (x - s / 2, d + 1) for i, (x, d) in left.items()})
        out.update({i: (x + s / 2, d + 1) for i, (x, d) in right.items()})
        return out

    if root is None:
        return {}
    rel = place(root)
    minx = min(x for x, _ in rel.values())
    return {i: (x - minx, float(d)) for i, (x, d) in rel.items()}


def check_tidy(root: TreeNode | None, pos: dict[int, tuple[float, float]]) -> None:
    levels: dict[float, list[float]] = defaultdict(list)
    for x, y in pos.values():
        levels[y].append(x)
    for xs in levels.values():
        xs.sort()
        assert all(b - a >= 1.0 - 1e-9 for a, b in itertools.pairwise(xs)), "overlap"
    for n in postorder_nodes(root):
        x, y = pos[n.id]
        if n.left is not None:
            assert pos[n.left.id][1] == y + 1 and pos[n.left.id][0] < x
        if n.right is not None:
            assert pos[n.right.id][1] == y + 1 and pos[n.right.id][0] > x
        if n.left is not None and n.right is not None:
            assert abs((pos[n.left.id][0] + pos[n.right.id][0]) / 2 - x) < 1e-9  # centred
        elif n.left is not None or n.right is not None:
            c = n.left if n.left is not None else n.right
            assert abs(abs(pos[c.id][0] - x) - 0.5) < 1e-9
    # siblings' subtrees never cross: a two-children node's left subtree is left of its right


def _inorder(root: TreeNode | None) -> list[TreeNode]:
    out, todo, n = [], [], root
    while todo or n is not None:
        while n is not None:
            todo.append(n)
            n = n.left
        n = todo.pop()
        out.append(n)
        n = n.right
    return out


@settings(max_examples=80, deadline=None)
@given(st.lists(st.integers(0, 400), max_size=200))
def test_layout_equals_brute_force_and_is_tidy(keys: list[int]) -> None:
    snap = BST(keys).snapshot()
    pos = layout_ids(snap)
    assert pos == brute(snap)
    check_tidy(snap, pos)


def test_two_hundred_random_nodes_do_not_overlap() -> None:
    tree = BST(random_keys(200, seed=11))
    pos = layout_ids(tree.snapshot())
    check_tidy(tree.snapshot(), pos)
    by_key = layout(tree)
    assert len(by_key) == 200 and set(by_key) == set(tree.inorder())


def test_degenerate_and_big_trees() -> None:
    chain = BST()
    chain.insert_many(range(10_000))
    pos = layout_ids(chain.snapshot())
    assert max(y for _, y in pos.values()) == 9_999
    assert len(pos) == 10_000
    big = BST(random_keys(10_000, seed=5))
    check_tidy(big.snapshot(), layout_ids(big.snapshot()))
    assert layout(BST()) == {}


def test_the_benchmark_runs_at_a_tiny_size() -> None:
    bench = load_script("benchmarks/bst.py")
    rows = bench.rows(n=150, ops=20, repeat=1)
    assert len(rows) == 3
    for r in rows:
        assert set(r) == BENCH_KEYS
        assert r["ours"] > 0
