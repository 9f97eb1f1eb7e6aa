"""Safe file I/O: atomic writes, upload-safe names, size limits, format sniffing.

A failed run must never leave a partial output file (as SQLite and Git promise): every writer
in cgvr goes through :func:`atomic_write`, which writes a temporary file in the target's folder
and renames it over the target only when the write completed.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
import unicodedata
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Literal

from cgvr.core.errors import InputError, TooLargeError

#: What a damaged zip archive raises while it is read (bad headers or CRCs, broken deflate
#: streams, impossible offsets, unsupported or encrypted members): catch these, after
#: ``InputError``, wherever a zip-based format (.zae, .npz, .gmg, .bsprofile) is read.
ZIP_ERRORS: tuple[type[BaseException], ...] = (
    zipfile.BadZipFile,
    zlib.error,
    OSError,
    EOFError,
    NotImplementedError,
    RuntimeError,
    ValueError,
)

MiB = 1024 * 1024

#: Default ceiling for one uploaded or read file (the studio and the CLI readers).
DEFAULT_MAX_BYTES = 512 * MiB


@contextlib.contextmanager
def atomic_write(
    path: str | os.PathLike[str], mode: Literal["w", "wb"] = "wb", *, encoding: str = "utf-8"
) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on success rename it onto ``path``.

    On any exception the temporary file is removed and ``path`` is left as it was.
    """
    target = Path(path)
    if target.is_dir():
        raise InputError(f"{target} is a folder; give a file name to write to")
    parent = target.parent
    if not parent.exists():
        raise InputError(f"cannot write {target}: folder {parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=parent)
    try:
        os.fchmod(fd, _new_file_mode(target))  # mkstemp makes 0600; give what open() would
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": encoding})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        Path(tmp).replace(target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            Path(tmp).unlink()
        raise


def _new_file_mode(target: Path) -> int:
    """The mode a plain ``open(target, "w")`` would leave: the old file's, else 0666 & ~umask."""
    try:
        return target.stat().st_mode & 0o7777
    except FileNotFoundError:
        return 0o666 & ~_current_umask()


def _current_umask() -> int:
    """The process umask, read without changing it where the OS allows (threads share it)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_write(path, "w") as fh:
        fh.write(text)


_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_filename(name: str, *, default: str = "upload") -> str:
    """A file name safe to create in our own folder, from a name a client sent.

    Drops any directory part (``../../etc/passwd`` becomes ``passwd``), normalizes Unicode,
    replaces anything outside ``[A-Za-z0-9._-]``, refuses hidden names and caps the length.
    """
    base = name.replace("\\", "/").rsplit("/", 1)[-1]
    base = unicodedata.normalize("NFKD", base).encode("ascii", "ignore").decode()
    base = _UNSAFE.sub("_", base).strip("._") or default
    stem, dot, ext = base.rpartition(".")
    if dot and len(ext) <= 10:
        return f"{stem[:100]}.{ext}"
    return base[:110]


def check_size(size: int, limit: int, what: str = "file") -> None:
    """Raise :class:`TooLargeError` when ``size`` bytes exceed ``limit``."""
    if size > limit:
        raise TooLargeError(
            f"{what} is {size / MiB:.1f} MiB, more than the {limit / MiB:.0f} MiB limit; "
            "use a smaller file or raise the limit"
        )


def read_bytes_limited(path: str | os.PathLike[str], limit: int = DEFAULT_MAX_BYTES) -> bytes:
    """Read a whole file, refusing missing paths, folders and files over ``limit`` bytes."""
    p = existing_file(path)
    check_size(p.stat().st_size, limit, str(p))
    return p.read_bytes()


def read_text_limited(
    path: str | os.PathLike[str], limit: int = DEFAULT_MAX_BYTES, *, what: str = "text"
) -> str:
    """Read a UTF-8 text file (BOM tolerated) with the same checks as :func:`read_bytes_limited`."""
    data = read_bytes_limited(path, limit)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{path} is not a UTF-8 {what} file (byte {exc.start} is not valid UTF-8)"
        ) from None


def existing_file(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path, or an InputError saying it is missing or not a file."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file; check the path")
    if not p.is_file():
        raise InputError(f"{p} is not a regular file")
    return p


# Magic numbers of the formats cgvr reads, for type-checking uploads without trusting names.
_MAGIC: list[tuple[bytes, int, str]] = [
    (b"RIFF", 0, "wav"),  # confirmed below: bytes 8..12 are WAVE
    (b"fLaC", 0, "flac"),
    (b"OggS", 0, "ogg"),
    (b"ID3", 0, "mp3"),
    (b"glTF", 0, "glb"),
    (b"\x89PNG\r\n\x1a\n", 0, "png"),
    (b"\xff\xd8\xff", 0, "jpeg"),
    (b"GIF8", 0, "gif"),
    (b"BM", 0, "bmp"),
    (b"ply", 0, "ply"),
    (b"\x1aE\xdf\xa3", 0, "webm"),
    (b"PK\x03\x04", 0, "zip"),  # also .zae (zipped COLLADA)
]


def sniff_format(head: bytes) -> str | None:
    """Guess a file's format from its first bytes (at least 64 are best); None if unknown.

    Text formats are recognized by their opening keyword: ``HIERARCHY`` (BVH), ``<?xml`` or
    ``<COLLADA`` (COLLADA), ``{`` or ``[`` (JSON/glTF JSON), ``ply``, and OBJ's statements;
    "csv" is UTF-8 text whose first line that is not a ``#`` comment has a comma.
    """
    for magic, offset, name in _MAGIC:
        if head[offset : offset + len(magic)] == magic:
            if name == "wav" and head[8:12] != b"WAVE":
                return "webp" if head[8:12] == b"WEBP" else None
            return name
    if head[4:8] == b"ftyp":
        return "mp4"
    if head[:2] in (b"\xff\xfe", b"\xfe\xff"):  # UTF-16 text with a byte-order mark
        head = head.decode("utf-16", errors="ignore").encode("utf-8", errors="ignore")
    text = head.lstrip(b"\xef\xbb\xbf").lstrip()
    if text.startswith(b"HIERARCHY"):
        return "bvh"
    if text.startswith(b"<?xml") or text.startswith(b"<COLLADA"):
        return "collada" if b"COLLADA" in head or text.startswith(b"<COLLADA") else "xml"
    if text.startswith(b"{") or text.startswith(b"["):
        return "json"
    first = text.split(b"\n", 1)[0].split(b" ", 1)[0]
    if first in {b"v", b"vt", b"vn", b"f", b"o", b"g", b"mtllib", b"#"} and b"\nv " in head:
        return "obj"
    if _is_csv(text):
        return "csv"
    return None


def _is_csv(text: bytes) -> bool:
    if b"\0" in text:
        return False
    try:
        lines = text.decode("utf-8").splitlines()
    except UnicodeDecodeError as exc:  # a character cut at the end of the head is fine
        if exc.start < len(text) - 3:
            return False
        lines = text[: exc.start].decode("utf-8").splitlines()
    rows = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    return bool(rows) and "," in rows[0] and rows[0].isprintable()


def writer_tag() -> str:
    """What a saved file records as its writer (``"written_by"``), so that a refusal of a
    newer format version can name it."""
    from cgvr import __version__

    return f"cgvr {__version__}"


def version_problem(
    version: object, *, current: int, what: str, written_by: object = None, remake: str = ""
) -> str | None:
    """Why a saved file of format ``version`` cannot be read by this cgvr, or None.

    Versions start at 1 (a file without one is version 1 by its reader's convention); one
    above ``current`` was written by a newer cgvr: the message names ``written_by`` and says to
    upgrade; ``remake`` says how to make a file again (for versions below 1).
    """
    if not isinstance(version, int) or isinstance(version, bool):
        return f"'version' must be an integer, got {str(version)[:80]!r}"
    if version > current:
        by = str(written_by).strip()[:80] if isinstance(written_by, str) else ""
        who = f" ({by})" if by else ""
        return (
            f"{what} format version {version} was written by a newer cgvr{who}; this "
            f"{writer_tag()} reads versions up to {current}: upgrade cgvr to read it"
        )
    if version < 1:
        tail = f"; {remake}" if remake else ""
        return f"{what} format version {version} does not exist (versions start at 1){tail}"
    return None


__all__ = [
    "DEFAULT_MAX_BYTES",
    "MiB",
    "atomic_write",
    "check_size",
    "existing_file",
    "read_bytes_limited",
    "read_text_limited",
    "safe_filename",
    "sniff_format",
    "version_problem",
    "write_bytes_atomic",
    "write_text_atomic",
    "writer_tag",
]
