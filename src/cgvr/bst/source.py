"""The C++ code-behind: the shipped ``cpp/bst.cpp`` and the line of each step kind in it.

Every step the visualizer shows names a *kind* (``"insert.less"``); :data:`STATEMENTS` says which
statement of which function of ``bst.cpp`` that kind executes, and the line numbers are found
in the file itself when this module is imported. Editing the C++ moves the highlighted lines with
it; removing a statement makes the import fail loudly instead of highlighting the wrong line.

:func:`instrumented_source` makes the ``--trace`` build: the same file, with ``bst_trace(N)``
added on each highlighted line (on the same line, so numbers do not move), whose executed line
sequence the tests compare with our step sequence.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

CPP_DIR = Path(__file__).parent / "cpp"
CPP_PATH = CPP_DIR / "bst.cpp"
DRIVER_PATH = CPP_DIR / "driver.cpp"
#: How a step names its file: relative to the repository root.
CPP_FILE = "src/cgvr/bst/cpp/bst.cpp"


def _one_child_case(child: str, missing: str, occurrence: int) -> dict[str, tuple[str, str, int]]:
    """deleteNode's case 2 for a node whose only child is on side ``child``: the test that the
    ``missing`` side is empty, then ``temp = tree``, ``tree = tree->child``, ``delete temp``
    (the right-child case comes first in the file, so its two shared lines are occurrence 0)."""
    return {
        f"delete.only_{child}": ("deleteNode", f"}} else if (tree->{missing} == nullptr) {{", 0),
        f"delete.temp_{child}": ("deleteNode", "node* temp = tree;", occurrence),
        f"delete.move_{child}": ("deleteNode", f"tree = tree->{child};", 0),
        f"delete.free_{child}": ("deleteNode", "delete temp;", occurrence),
    }


#: kind -> (function, statement text without comment, which occurrence in that function).
STATEMENTS: dict[str, tuple[str, str, int]] = {
    "insert.null": ("insert", "if (tree == nullptr) {", 0),
    "insert.new": ("insert", "return new node{key, nullptr, nullptr, 1};", 0),
    "insert.less": ("insert", "if (key < tree->key) {", 0),
    "insert.left": ("insert", "tree->left = insert(tree->left, key);", 0),
    "insert.greater": ("insert", "} else if (key > tree->key) {", 0),
    "insert.right": ("insert", "tree->right = insert(tree->right, key);", 0),
    "insert.dup": ("insert", "} else if (count_duplicates) {", 0),
    "insert.count": ("insert", "tree->count++;", 0),
    "insert.return": ("insert", "return tree;", 0),
    "search.null": ("search", "if (tree == nullptr) {", 0),
    "search.notfound": ("search", "return nullptr;", 0),
    "search.less": ("search", "} else if (target < tree->key) {", 0),
    "search.left": ("search", "return search(tree->left, target);", 0),
    "search.greater": ("search", "} else if (target > tree->key) {", 0),
    "search.right": ("search", "return search(tree->right, target);", 0),
    "search.found": ("search", "return tree;", 0),
    "findMin.null": ("findMin", "if (tree == nullptr) {", 0),
    "findMin.empty": ("findMin", "return nullptr;", 0),
    "findMin.test": ("findMin", "if (tree->left == nullptr) {", 0),
    "findMin.found": ("findMin", "return tree;", 0),
    "findMin.recurse": ("findMin", "return findMin(tree->left);", 0),
    "findMax.null": ("findMax", "if (tree == nullptr) {", 0),
    "findMax.empty": ("findMax", "return nullptr;", 0),
    "findMax.test": ("findMax", "if (tree->right == nullptr) {", 0),
    "findMax.found": ("findMax", "return tree;", 0),
    "findMax.recurse": ("findMax", "return findMax(tree->right);", 0),
    "delete.null": ("deleteNode", "if (tree == nullptr) {", 0),
    "delete.notfound": ("deleteNode", "return nullptr;", 0),
    "delete.less": ("deleteNode", "if (target < tree->key) {", 0),
    "delete.left": ("deleteNode", "tree->left = deleteNode(tree->left, target);", 0),
    "delete.greater": ("deleteNode", "} else if (target > tree->key) {", 0),
    "delete.right": ("deleteNode", "tree->right = deleteNode(tree->right, target);", 0),
    "delete.dup": ("deleteNode", "} else if (tree->count > 1) {", 0),
    "delete.decrement": ("deleteNode", "tree->count--;", 0),
    "delete.leaf": (
        "deleteNode",
        "} else if (tree->left == nullptr && tree->right == nullptr) {",
        0,
    ),
    "delete.free_leaf": ("deleteNode", "delete tree;", 0),
    "delete.null_leaf": ("deleteNode", "tree = nullptr;", 0),
    **_one_child_case("right", "left", 0),
    **_one_child_case("left", "right", 1),
    "delete.successor": ("deleteNode", "node* temp = findMin(tree->right);", 0),
    "delete.copy_key": ("deleteNode", "tree->key = temp->key;", 0),
    "delete.copy_count": ("deleteNode", "tree->count = temp->count;", 0),
    "delete.reset_count": ("deleteNode", "temp->count = 1;", 0),
    "delete.remove_successor": (
        "deleteNode",
        "tree->right = deleteNode(tree->right, temp->key);",
        0,
    ),
    "delete.return": ("deleteNode", "return tree;", 0),
}
for _order, _first, _second in (
    ("inorder", "left", "right"),
    ("preorder", "left", "right"),
    ("postorder", "left", "right"),
):
    STATEMENTS[f"{_order}.null"] = (_order, "if (tree == nullptr) {", 0)
    STATEMENTS[f"{_order}.return"] = (_order, "return;", 0)
    STATEMENTS[f"{_order}.left"] = (_order, f"{_order}(tree->left, out);", 0)
    STATEMENTS[f"{_order}.visit"] = (_order, "out.push_back(tree->key);", 0)
    STATEMENTS[f"{_order}.right"] = (_order, f"{_order}(tree->right, out);", 0)
STATEMENTS.update(
    {
        "levelorder.root": ("levelorder", "if (tree != nullptr) {", 0),
        "levelorder.push_root": ("levelorder", "waiting.push(tree);", 0),
        "levelorder.while": ("levelorder", "while (!waiting.empty()) {", 0),
        "levelorder.front": ("levelorder", "node* current = waiting.front();", 0),
        "levelorder.pop": ("levelorder", "waiting.pop();", 0),
        "levelorder.visit": ("levelorder", "out.push_back(current->key);", 0),
        "levelorder.has_left": ("levelorder", "if (current->left != nullptr) {", 0),
        "levelorder.push_left": ("levelorder", "waiting.push(current->left);", 0),
        "levelorder.has_right": ("levelorder", "if (current->right != nullptr) {", 0),
        "levelorder.push_right": ("levelorder", "waiting.push(current->right);", 0),
    }
)

_FUNCTION_RE = re.compile(r"^[A-Za-z_][\w:<>*& ]*?\b(\w+)\(.*\)\s*\{\s*$")


@dataclass(frozen=True)
class Listing:
    """The C++ file as the page shows it: its lines and where each function starts and ends."""

    file: str
    lines: tuple[str, ...]
    functions: dict[str, tuple[int, int]]  # name -> (first line, last line), 1-based
    kinds: dict[str, int]  # step kind -> line number

    def code(self, line: int) -> str:
        """The text of a 1-based line, without its indentation."""
        return self.lines[line - 1].strip()

    def function_at(self, line: int) -> str | None:
        for name, (first, last) in self.functions.items():
            if first <= line <= last:
                return name
        return None


def _strip_comment(text: str) -> str:
    return text.split("//", 1)[0].strip()


def parse_listing(text: str, file: str = CPP_FILE) -> Listing:
    """Find the functions of ``text`` and the line of every kind in :data:`STATEMENTS`."""
    lines = tuple(text.splitlines())
    functions: dict[str, tuple[int, int]] = {}
    start: tuple[str, int] | None = None
    for number, line in enumerate(lines, start=1):
        if start is None:
            m = _FUNCTION_RE.match(line)
            if m and not line.startswith((" ", "\t")):
                start = (m.group(1), number)
        elif line.startswith("}"):
            functions[start[0]] = (start[1], number)
            start = None
    kinds: dict[str, int] = {}
    for kind, (function, statement, occurrence) in STATEMENTS.items():
        if function not in functions:
            raise RuntimeError(f"{file}: function {function}() not found (needed for {kind})")
        first, last = functions[function]
        hits = [n for n in range(first, last + 1) if _strip_comment(lines[n - 1]) == statement]
        if len(hits) <= occurrence:
            raise RuntimeError(f"{file}: {function}() has no statement {statement!r} ({kind})")
        kinds[kind] = hits[occurrence]
    return Listing(file, lines, functions, kinds)


@cache
def listing() -> Listing:
    """The shipped ``bst.cpp``, parsed once."""
    return parse_listing(CPP_PATH.read_text(encoding="utf-8"))


def line_of(kind: str) -> int:
    """The line of ``bst.cpp`` a step of this kind highlights."""
    return listing().kinds[kind]


_CONDITION_RE = re.compile(r"\b(if|while) \(")


def instrumented_source() -> str:
    """``bst.cpp`` with ``bst_trace(N)`` on every highlighted line N, numbers unchanged.

    A condition (``if (`` / ``else if (`` / ``while (``) gets ``bst_trace(N),`` inside it, so
    the call runs each time the condition is evaluated; any other statement gets
    ``bst_trace(N);`` in front of it (every such line is inside braces).
    """
    lst = listing()
    out = list(lst.lines)
    for number in sorted(set(lst.kinds.values())):
        line = out[number - 1]
        m = _CONDITION_RE.search(line)
        if m:
            out[number - 1] = line[: m.end()] + f"bst_trace({number}), " + line[m.end() :]
        else:
            indent = len(line) - len(line.lstrip())
            out[number - 1] = line[:indent] + f"bst_trace({number}); " + line[indent:]
    return "\n".join(out) + "\n"


__all__ = [
    "CPP_DIR",
    "CPP_FILE",
    "CPP_PATH",
    "DRIVER_PATH",
    "STATEMENTS",
    "Listing",
    "instrumented_source",
    "line_of",
    "listing",
    "parse_listing",
]
