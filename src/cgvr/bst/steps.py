"""Operations as step generators (paper §3 B–D): one :class:`Step` per executed C++ line.

Each generator runs the paper's recursive algorithm on a :class:`~cgvr.bst.tree.BST`, changing
it exactly when the C++ of ``cpp/bst.cpp`` would, and yields a step for every line of that file
it executes, in order: the same sequence the ``--trace`` build of the C++ prints. The recursion
is simulated with an explicit stack (shown as the call stack), so a degenerate 10 000-node tree
is no problem for Python's recursion limit.

A generator must be run to its end for the tree to be in its final state (:func:`run`).
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from cgvr.bst.source import CPP_FILE, line_of, listing
from cgvr.bst.tree import BST, TreeNode, _Node, check_key, to_nested
from cgvr.core.errors import InputError

#: The operations, as the CLI and the page name them.
KEYED_OPS = ("insert", "search", "delete")
PLAIN_OPS = ("min", "max", "inorder", "preorder", "postorder", "levelorder")
OPS = KEYED_OPS + PLAIN_OPS


class Frame(NamedTuple):
    """One call on the (persistent) call stack: the call as text and the frame below it."""

    label: str
    below: Frame | None
    depth: int


def push(stack: Frame | None, label: str) -> Frame:
    return Frame(label, stack, 1 if stack is None else stack.depth + 1)


def frames(stack: Frame | None) -> list[str]:
    """The call stack bottom-first (``main``'s call first, the running call last)."""
    out: list[str] = []
    while stack is not None:
        out.append(stack.label)
        stack = stack.below
    return out[::-1]


@dataclass(frozen=True, slots=True)
class Step:
    """One executed C++ line and what it did.

    ``line``/``code``: the line of :data:`~cgvr.bst.source.CPP_FILE` and its text; ``ids``/
    ``keys``: highlighted nodes; ``edge``: (parent id, child id) followed; ``compare``: the
    comparison made (``"40 < 50"``); ``text``: one plain sentence; ``tree``: the snapshot after
    the line ran; ``emitted``: the key a traversal output here; ``move``: (from id, to id) when
    a key is copied into another node (two-children delete).
    """

    step: int
    op: str
    kind: str
    line: int
    text: str
    tree: TreeNode | None
    ids: tuple[int, ...] = ()
    keys: tuple[int, ...] = ()
    edge: tuple[int, int] | None = None
    compare: str | None = None
    emitted: int | None = None
    move: tuple[int, int] | None = None
    call: Frame | None = field(default=None, repr=False)

    @property
    def code(self) -> str:
        return listing().code(self.line)

    @property
    def file(self) -> str:
        return CPP_FILE

    @property
    def stack(self) -> list[str]:
        return frames(self.call)

    @property
    def depth(self) -> int:
        return 0 if self.call is None else self.call.depth

    def to_dict(self, *, tree: bool = True, counts: bool = False) -> dict[str, Any]:
        """The CLI's JSON form: ``step, op, line, code, file, keys, text, tree`` and the rest."""
        keys_by_id = dict(zip(self.ids, self.keys, strict=True))
        d: dict[str, Any] = {
            "step": self.step,
            "op": self.op,
            "kind": self.kind,
            "line": self.line,
            "code": self.code,
            "file": self.file,
            "keys": list(self.keys),
            "text": self.text,
            "compare": self.compare,
            "edge": None if self.edge is None else [keys_by_id.get(i, i) for i in self.edge],
            "emitted": self.emitted,
            "stack": self.stack,
        }
        if tree:
            d["tree"] = to_nested(self.tree, counts=counts)
        return d


@dataclass(frozen=True)
class Operation:
    """One operation to run: ``name`` in :data:`OPS`, ``key`` for insert/search/delete."""

    name: str
    key: int | None = None

    def __post_init__(self) -> None:
        if self.name not in OPS:
            raise InputError(f"unknown operation {self.name!r}: use one of {', '.join(OPS)}")
        if self.name in KEYED_OPS:
            object.__setattr__(self, "key", check_key(self.key))
        elif self.key is not None:
            raise InputError(f"{self.name} takes no key")

    def __str__(self) -> str:
        return self.name if self.key is None else f"{self.name} {self.key}"


class _Ctx:
    """Builds steps: numbering, the op label, the current snapshot."""

    def __init__(self, tree: BST, op: str) -> None:
        self.tree = tree
        self.op = op
        self.n = 0

    def step(
        self,
        kind: str,
        text: str,
        call: Frame | None,
        nodes: Iterable[_Node | None] = (),
        *,
        edge: tuple[_Node, _Node | None] | None = None,
        compare: str | None = None,
        emitted: int | None = None,
        move: tuple[int, int] | None = None,
    ) -> Step:
        self.n += 1
        hl = [n for n in nodes if n is not None]
        e = None
        if edge is not None and edge[1] is not None:
            e = (edge[0].id, edge[1].id)
        return Step(
            self.n,
            self.op,
            kind,
            line_of(kind),
            text,
            self.tree.snapshot(),
            tuple(n.id for n in hl),
            tuple(n.key for n in hl),
            e,
            compare,
            emitted,
            move,
            call,
        )


def _lbl(n: _Node | None) -> str:
    return "nullptr" if n is None else str(n.key)


def _side_name(side: str) -> str:
    return "left" if side == "L" else "right"


def _compare_steps(
    ctx: _Ctx,
    fn: str,
    key: int,
    node: _Node,
    call: Frame,
    go: str,
    into: Callable[[_Node, str, _Node | None], str],
    equal: str,
) -> Generator[Step, None, str]:
    """``if (key < tree->data) … else if (key > tree->data) …``, the descent the three keyed
    functions share (paper §3 B–D): a step for each comparison made and, when one holds, the
    step into that child. ``go`` says what the true comparison leads to (``{side}``: left or
    right), ``into`` narrates the step into the child, ``equal`` ends the narration of the
    second false comparison (``{key}``, ``{node}``). Returns "L", "R", or "=" when equal."""
    for side, sym, kind, line in (("L", "<", "less", "left"), ("R", ">", "greater", "right")):
        child = node.left if side == "L" else node.right
        cmp = f"{key} {sym} {node.key}"
        if key < node.key if side == "L" else key > node.key:
            text = f"{cmp}: {go.format(side=_side_name(side))}"
            yield ctx.step(f"{fn}.{kind}", text, call, [node], compare=cmp)
            text = into(node, _side_name(side), child)
            yield ctx.step(f"{fn}.{line}", text, call, [node, child], edge=(node, child))
            return side
        end = "." if side == "L" else equal.format(key=key, node=node.key)
        yield ctx.step(f"{fn}.{kind}", f"{cmp} is false{end}", call, [node], compare=cmp)
    return "="


#: How search and deleteNode narrate their descent: the "not found" return (``{key}``), where
#: a true comparison leads (``{side}``), the step into the child (``{side}``, ``{node}``) and
#: the end of the second false comparison (``{key}``, ``{node}``).
_DESCENT: dict[str, tuple[str, str, str, str]] = {
    "search": (
        "Return nullptr: {key} is not in the tree (not found).",
        "search the {side} subtree.",
        "Call search on the {side} child of {node}.",
        ": so {key} = {node}.",
    ),
    "delete": (
        "Return nullptr: {key} is not in the tree (not found), nothing to delete.",
        "delete from the {side} subtree.",
        "Call deleteNode on the {side} child of {node}.",
        ": found {key}, the node to delete.",
    ),
}


def _visit_steps(
    ctx: _Ctx, fn: str, node: _Node | None, parent: _Node | None, target: int, call: Frame
) -> Generator[Step, None, str | None]:
    """One level of the descent search and deleteNode share (paper §3 C–D), narrated as
    :data:`_DESCENT` says: the nullptr test (an empty subtree ends in the "not found" return),
    then, on a node, the comparisons of :func:`_compare_steps`. Returns "L", "R", "=" (found)
    or None (not found)."""
    missing, go, into, equal = _DESCENT[fn]
    if node is None:
        yield ctx.step(f"{fn}.null", "The subtree is empty (nullptr).", call, [parent])
        yield ctx.step(f"{fn}.notfound", missing.format(key=target), call, [parent])
        return None
    yield ctx.step(f"{fn}.null", f"Visit {node.key}: not empty.", call, [node])
    return (
        yield from _compare_steps(
            ctx, fn, target, node, call, go,
            lambda n, side, child: into.format(side=side, node=n.key), equal,
        )
    )  # fmt: skip


def _descend(
    ctx: _Ctx,
    fn: str,
    name: str,
    node: _Node | None,
    parent: _Node | None,
    side: str,
    target: int,
    call: Frame | None,
) -> Generator[
    Step, None, tuple[_Node | None, _Node | None, str, Frame, list[tuple[_Node, Frame]]]
]:
    """The recursive descent of search and deleteNode (C++ ``name``) unrolled: one call a level
    (:func:`_visit_steps`) down to the target or an empty subtree. Returns the node found (None:
    not found), its parent and side, the innermost call and the callers passed on the way (node,
    frame), outermost first, for the returns."""
    path: list[tuple[_Node, Frame]] = []
    while True:
        frame = push(call, f"{name}(tree={_lbl(node)}, target={target})")
        went = yield from _visit_steps(ctx, fn, node, parent, target, frame)
        if went is None or went == "=":
            return (None if went is None else node), parent, side, frame, path
        assert node is not None
        path.append((node, frame))
        parent, side, node, call = node, went, node.left if went == "L" else node.right, frame


def _return_steps(
    ctx: _Ctx, kind: str, path: list[tuple[_Node, Frame]], back: str
) -> Iterator[Step]:
    """The unrolled recursion returning, innermost call first: each caller on ``path`` (node,
    its frame) has its child link set and returns its node (``back``, with ``{key}``)."""
    for n, frame in reversed(path):
        yield ctx.step(kind, back.format(key=n.key), frame, [n])


def insert_steps(tree: BST, key: int) -> Iterator[Step]:
    """Insert ``key`` (paper §3 B): compare down to an empty spot, link a new node there."""
    key = check_key(key)
    ctx = _Ctx(tree, f"insert {key}")
    node, parent, side = tree._root, None, "L"
    path: list[tuple[_Node, Frame]] = []
    call: Frame | None = None
    while True:
        call = push(call, f"insert(tree={_lbl(node)}, key={key})")
        if node is None:
            where = (
                "the root" if parent is None else f"the {_side_name(side)} child of {parent.key}"
            )
            yield ctx.step(
                "insert.null", f"The spot is empty (nullptr): {key} goes here.", call, [parent]
            )
            new = tree._new_node(key)
            tree._replace(parent, side, new)
            yield ctx.step(
                "insert.new",
                f"Create node {key}; it becomes {where}.",
                call,
                [new],
                edge=(parent, new) if parent is not None else None,
            )
            break
        yield ctx.step(
            "insert.null", f"Visit {node.key}: not empty, so compare {key} with it.", call, [node]
        )
        went = yield from _compare_steps(
            ctx,
            "insert",
            key,
            node,
            call,
            "go to the {side} child.",
            lambda n, side, child: (
                f"Insert {key} into the {side} subtree of {n.key}"
                + (" (empty)." if child is None else f" (rooted at {child.key}).")
            ),
            ": {key} is already in the tree.",
        )
        if went != "=":
            path.append((node, call))
            parent, side, node = node, went, node.left if went == "L" else node.right
            continue
        if tree.count_duplicates:
            yield ctx.step(
                "insert.dup", "Duplicates are counted: add one to this node's count.", call, [node]
            )
            node.count += 1
            tree._dirty(node)
            yield ctx.step(
                "insert.count", f"{key} is now in the tree {node.count} times.", call, [node]
            )
        else:
            yield ctx.step("insert.dup", "Duplicates are not counted: do nothing.", call, [node])
        yield ctx.step("insert.return", f"Return {node.key} unchanged.", call, [node])
        break
    yield from _return_steps(
        ctx,
        "insert.return",
        path,
        "Back in insert({key}): the link is set; return {key} to the caller.",
    )


def search_steps(tree: BST, key: int) -> Iterator[Step]:
    """Search for ``key`` (paper §3 C); a missing key ends in a "not found" step, not an error."""
    key = check_key(key)
    ctx = _Ctx(tree, f"search {key}")
    node, _, _, call, _ = yield from _descend(
        ctx, "search", "search", tree._root, None, "L", key, None
    )
    if node is not None:
        yield ctx.step("search.found", f"Found {key}: return this node.", call, [node])


def _extreme_steps(
    ctx: _Ctx, start: _Node | None, call: Frame | None, which: str
) -> Iterator[Step | _Node | None]:
    """findMin / findMax from ``start``; the last item yielded is the node found (or None)."""
    fn = "findMin" if which == "min" else "findMax"
    word = "left" if which == "min" else "right"
    node = start
    while True:
        call = push(call, f"{fn}(tree={_lbl(node)})")
        if node is None:
            yield ctx.step(f"{fn}.null", "The tree is empty (nullptr).", call)
            yield ctx.step(
                f"{fn}.empty", f"Return nullptr: an empty tree has no {which}imum.", call
            )
            yield None
            return
        yield ctx.step(f"{fn}.null", f"Visit {node.key}: not empty.", call, [node])
        nxt = node.left if which == "min" else node.right
        if nxt is None:
            yield ctx.step(f"{fn}.test", f"{node.key} has no {word} child.", call, [node])
            yield ctx.step(
                f"{fn}.found", f"So {node.key} is the {which}imum: return it.", call, [node]
            )
            yield node
            return
        yield ctx.step(f"{fn}.test", f"{node.key} has a {word} child, {nxt.key}.", call, [node])
        yield ctx.step(
            f"{fn}.recurse",
            f"Keep going {word}: {fn} of {nxt.key}.",
            call,
            [node, nxt],
            edge=(node, nxt),
        )
        node = nxt


def extreme_steps(tree: BST, which: str) -> Iterator[Step]:
    """Find the minimum (``"min"``) or maximum (``"max"``): keep going left / right."""
    if which not in ("min", "max"):
        raise InputError(f"which must be 'min' or 'max', not {which!r}")
    ctx = _Ctx(tree, which)
    for item in _extreme_steps(ctx, tree._root, None, which):
        if isinstance(item, Step):
            yield item


def _delete_steps(
    ctx: _Ctx,
    node: _Node | None,
    parent: _Node | None,
    side: str,
    target: int,
    call: Frame | None,
) -> Iterator[Step]:
    """deleteNode(tree=node, target) with its recursion unrolled (paper §3 D, Fig. 3)."""
    found, parent, side, call, path = yield from _descend(
        ctx, "delete", "deleteNode", node, parent, side, target, call
    )
    if found is not None:
        yield from _remove_steps(ctx, found, parent, side, call)
    yield from _return_steps(
        ctx, "delete.return", path, "Back in deleteNode({key}): the link is set; return {key}."
    )


def _remove_steps(
    ctx: _Ctx, node: _Node, parent: _Node | None, side: str, call: Frame
) -> Iterator[Step]:
    """deleteNode on the node holding the target: one copy less, or the leaf, one-child or
    two-children case (paper §3 D, Fig. 3)."""
    tree = ctx.tree
    key = node.key
    if node.count > 1:
        yield ctx.step("delete.dup", f"{key} is in the tree {node.count} times.", call, [node])
        node.count -= 1
        tree._dirty(node)
        yield ctx.step("delete.decrement", f"Remove one copy: {node.count} left.", call, [node])
        yield ctx.step("delete.return", f"Return {key}.", call, [node])
        return
    yield ctx.step("delete.dup", f"{key} is in the tree once: remove the node.", call, [node])
    left, right = node.left, node.right
    if left is None and right is None:
        yield ctx.step("delete.leaf", f"Case 1: {key} is a leaf (no children).", call, [node])
        tree._replace(parent, side, None)
        tree._freed(node)
        yield ctx.step("delete.free_leaf", f"delete tree: node {key} is freed.", call, [parent])
        yield ctx.step(
            "delete.null_leaf",
            "tree = nullptr: the caller gets an empty subtree.",
            call,
            [parent],
        )
        yield ctx.step("delete.return", "Return nullptr to the caller.", call, [parent])
        return
    yield ctx.step("delete.leaf", f"{key} is not a leaf.", call, [node])
    if left is None or right is None:
        child = right if left is None else left
        assert child is not None
        sfx = "right" if left is None else "left"
        if left is None:
            yield ctx.step(
                "delete.only_right",
                f"Case 2: {key} has only a right child, {child.key}.",
                call,
                [node, child],
                edge=(node, child),
            )
        else:
            yield ctx.step("delete.only_right", f"{key} has a left child.", call, [node])
            yield ctx.step(
                "delete.only_left",
                f"Case 2: {key} has only a left child, {child.key}.",
                call,
                [node, child],
                edge=(node, child),
            )
        yield ctx.step(f"delete.temp_{sfx}", f"temp = tree: remember node {key}.", call, [node])
        tree._replace(parent, side, child)
        tree._freed(node)
        yield ctx.step(
            f"delete.move_{sfx}",
            f"tree = tree->{sfx}: {child.key} takes the place of {key}.",
            call,
            [child],
        )
        yield ctx.step(f"delete.free_{sfx}", f"delete temp: node {key} is freed.", call, [child])
        yield ctx.step("delete.return", f"Return {child.key} to the caller.", call, [child])
        return
    yield ctx.step("delete.only_right", f"{key} has a left child.", call, [node])
    yield ctx.step("delete.only_left", f"{key} has a right child too.", call, [node])
    assert right is not None
    yield ctx.step(
        "delete.successor",
        f"Case 3: {key} has two children. Find the minimum "
        f"of its right subtree (rooted at {right.key}).",
        call,
        [node, right],
        edge=(node, right),
    )
    succ: _Node | None = None
    for item in _extreme_steps(ctx, right, call, "min"):
        if isinstance(item, Step):
            yield item
        else:
            succ = item
    assert succ is not None
    node.key = succ.key
    tree._dirty(node)
    yield ctx.step(
        "delete.copy_key",
        f"temp is {succ.key}: copy its key into the node of {key}, which now holds {succ.key}.",
        call,
        [node, succ],
        move=(succ.id, node.id),
    )
    node.count = succ.count
    tree._dirty(node)
    yield ctx.step("delete.copy_count", f"Copy its count ({succ.count}) too.", call, [node])
    succ.count = 1
    tree._dirty(succ)
    yield ctx.step(
        "delete.reset_count",
        f"temp->count = 1, so that the next call removes the node of {succ.key}, not one copy.",
        call,
        [succ],
    )
    yield ctx.step(
        "delete.remove_successor",
        f"Now delete the old {succ.key} from the right subtree.",
        call,
        [node, node.right],
        edge=(node, node.right),
    )
    yield from _delete_steps(ctx, node.right, node, "R", succ.key, call)
    yield ctx.step("delete.return", f"Return {node.key} to the caller.", call, [node])


def delete_steps(tree: BST, key: int) -> Iterator[Step]:
    """Delete ``key`` (paper §3 D): find it, then the leaf / one-child / two-children case."""
    key = check_key(key)
    ctx = _Ctx(tree, f"delete {key}")
    yield from _delete_steps(ctx, tree._root, None, "L", key, None)


def traversal_steps(tree: BST, order: str) -> Iterator[Step]:
    """The in-, pre-, post- (recursive) or level-order (queue) traversal; ``emitted`` = output."""
    if order == "levelorder":
        yield from _levelorder_steps(tree)
        return
    if order not in ("inorder", "preorder", "postorder"):
        raise InputError(f"unknown traversal {order!r}: inorder, preorder, postorder, levelorder")
    ctx = _Ctx(tree, order)
    # frames of (node, parent, state, call): state 0 = entered, 1 = after left, 2 = after right
    seq = {
        "inorder": ("left", "visit", "right"),
        "preorder": ("visit", "left", "right"),
        "postorder": ("left", "right", "visit"),
    }[order]
    todo: list[list[Any]] = [[tree._root, None, 0, push(None, f"{order}(tree={_lbl(tree._root)})")]]
    while todo:
        top = todo[-1]
        node, parent, state, call = top
        if state == 0:
            if node is None:
                yield ctx.step(f"{order}.null", "Empty subtree (nullptr).", call, [parent])
                yield ctx.step(f"{order}.return", "Nothing here: return.", call, [parent])
                todo.pop()
                continue
            yield ctx.step(f"{order}.null", f"Visit {node.key}: not empty.", call, [node])
        if state == 3:
            todo.pop()
            continue
        action = seq[state]
        top[2] = state + 1
        if action == "visit":
            yield ctx.step(f"{order}.visit", f"Output {node.key}.", call, [node], emitted=node.key)
            continue
        child = node.left if action == "left" else node.right
        yield ctx.step(
            f"{order}.{action}",
            f"Go to the {action} subtree of {node.key}"
            + (" (empty)." if child is None else f" (rooted at {child.key})."),
            call,
            [node, child],
            edge=(node, child),
        )
        todo.append([child, node, 0, push(call, f"{order}(tree={_lbl(child)})")])


def _levelorder_steps(tree: BST) -> Iterator[Step]:
    from collections import deque

    ctx = _Ctx(tree, "levelorder")
    call = push(None, f"levelorder(tree={_lbl(tree._root)})")
    root = tree._root
    waiting: deque[_Node] = deque()
    if root is None:
        yield ctx.step("levelorder.root", "The tree is empty: nothing to queue.", call)
    else:
        yield ctx.step(
            "levelorder.root",
            f"The tree is not empty: start at the root, {root.key}.",
            call,
            [root],
        )
        waiting.append(root)
        yield ctx.step("levelorder.push_root", f"Queue {root.key}.", call, [root])
    while True:
        if not waiting:
            yield ctx.step("levelorder.while", "The queue is empty: done.", call)
            return
        yield ctx.step(
            "levelorder.while", f"The queue holds {len(waiting)} node(s).", call, [waiting[0]]
        )
        current = waiting[0]
        yield ctx.step(
            "levelorder.front", f"Take {current.key}, the front of the queue.", call, [current]
        )
        waiting.popleft()
        yield ctx.step("levelorder.pop", f"Remove {current.key} from the queue.", call, [current])
        yield ctx.step(
            "levelorder.visit", f"Output {current.key}.", call, [current], emitted=current.key
        )
        for side, child in (("left", current.left), ("right", current.right)):
            if child is None:
                yield ctx.step(
                    f"levelorder.has_{side}", f"{current.key} has no {side} child.", call, [current]
                )
            else:
                yield ctx.step(
                    f"levelorder.has_{side}",
                    f"{current.key} has a {side} child, {child.key}.",
                    call,
                    [current, child],
                    edge=(current, child),
                )
                waiting.append(child)
                yield ctx.step(f"levelorder.push_{side}", f"Queue {child.key}.", call, [child])


def steps_for(tree: BST, op: Operation) -> Iterator[Step]:
    """The step generator of one operation."""
    if op.name == "insert":
        return insert_steps(tree, op.key)  # type: ignore[arg-type]
    if op.name == "search":
        return search_steps(tree, op.key)  # type: ignore[arg-type]
    if op.name == "delete":
        return delete_steps(tree, op.key)  # type: ignore[arg-type]
    if op.name in ("min", "max"):
        return extreme_steps(tree, op.name)
    return traversal_steps(tree, op.name)


def run(tree: BST, ops: Iterable[Operation], *, first: int = 1) -> list[Step]:
    """Run the operations in order and return all their steps, numbered from ``first``."""
    out: list[Step] = []
    n = first
    for op in ops:
        for s in steps_for(tree, op):
            out.append(_renumber(s, n))
            n += 1
    return out


def _renumber(s: Step, n: int) -> Step:
    if s.step == n:
        return s
    return Step(
        n,
        s.op,
        s.kind,
        s.line,
        s.text,
        s.tree,
        s.ids,
        s.keys,
        s.edge,
        s.compare,
        s.emitted,
        s.move,
        s.call,
    )


def result_of(steps: list[Step]) -> Any:
    """What an operation's steps produced: found / not found, the min, the traversal keys."""
    if not steps:
        return None
    last = steps[-1]
    name = last.op.split()[0]
    if name == "search":
        return last.kind == "search.found"
    if name in ("min", "max"):
        return last.keys[0] if last.kind.endswith(".found") else None
    if name in PLAIN_OPS:
        return [s.emitted for s in steps if s.emitted is not None]
    if name == "delete":
        return not any(s.kind == "delete.notfound" for s in steps)
    return any(s.kind == "insert.new" for s in steps)


__all__ = [
    "KEYED_OPS",
    "OPS",
    "PLAIN_OPS",
    "Frame",
    "Operation",
    "Step",
    "delete_steps",
    "extreme_steps",
    "frames",
    "insert_steps",
    "result_of",
    "run",
    "search_steps",
    "steps_for",
    "traversal_steps",
]
