"""The ``cgvr`` command: discovers each package's ``cli`` module and runs one command.

Every error cgvr raises on purpose (:class:`~cgvr.core.errors.CgvrError`) ends as one line
``error: ...`` on stderr with exit code 2 (bad input) or 1 (our fault); other exceptions end the
same way with exit code 1. ``--debug`` (anywhere on the line) shows the traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import pkgutil
import sys
import traceback
from collections.abc import Sequence
from types import ModuleType

import cgvr
from cgvr.core.command import ArgumentParser, HelpFormatter, add_command, emit
from cgvr.core.doctor import Check, core_checks
from cgvr.core.errors import CgvrError

DESCRIPTION = """\
cgvr: ten published computer-graphics, animation and VR systems, as commands.

Each group below is one system (or the shared core's tools); run `cgvr GROUP --help`.
`cgvr studio` opens the local web studio; `cgvr doctor` tells what optional parts are present.
"""


#: The package whose ``cli`` module registers each top-level command. Running a command
#: imports only that package's CLI: importing every system (NumPy, SciPy, Numba, OpenCV,
#: MediaPipe...) costs seconds, which a short command should not pay. ``cgvr --help``, ``cgvr
#: doctor`` and a name not listed here (a new package) import them all, so the table can only
#: make things faster, never hide a command; tests/test_cli.py checks it against discovery.
COMMAND_PACKAGES: dict[str, str] = {
    "ar": "ar",
    "audio": "core",
    "batch": "batch",
    "bodyspeech": "bodyspeech",
    "bodyspeech-profile": "bodyspeech",
    "bst": "bst",
    "chromakey": "chromakey",
    "collada": "collada",
    "dae2json": "collada",
    "ecs": "ecs",
    "expression": "expression",
    "face": "face",
    "game": "ecs",
    "gesture": "gesture",
    "lipsync": "face",
    "motion": "core",
    "planet": "planet",
    "plasma": "plasma",
    "speech": "speech",
    "studio": "studio",
    "talk": "talkinghead",
    "talkinghead": "talkinghead",
}


def _import_command_module(package: str) -> ModuleType | None:
    """``cgvr.<package>.cli``, or None (with a warning on stderr) when it fails to import."""
    try:
        return importlib.import_module(f"cgvr.{package}.cli")
    except Exception as exc:  # keep the rest of the CLI usable
        print(f"warning: the '{package}' commands are unavailable: {exc}", file=sys.stderr)
        return None


def discover_command_modules() -> list[ModuleType]:
    """Import ``cgvr.<package>.cli`` for every subpackage that has one, in name order.

    A package whose CLI fails to import (a missing optional library, say) is reported on
    stderr and left out, so one broken system never takes the whole command down.
    """
    modules = []
    for info in sorted(pkgutil.iter_modules(cgvr.__path__), key=lambda m: m.name):
        if not info.ispkg or importlib.util.find_spec(f"cgvr.{info.name}.cli") is None:
            continue
        module = _import_command_module(info.name)
        if module is not None:
            modules.append(module)
    return modules


def command_modules_for(args: Sequence[str]) -> list[ModuleType]:
    """The CLI modules a command line needs: the one package that owns its command, when
    :data:`COMMAND_PACKAGES` knows it and it imports; otherwise every package's."""
    command = next((a for a in args if not a.startswith("-")), None)
    if command is None and "--version" in args:
        return []
    package = COMMAND_PACKAGES.get(command or "")
    if package is not None and command != "doctor":
        module = _import_command_module(package)
        if module is not None:
            return [module]
    return discover_command_modules()


def run_doctor(args: argparse.Namespace) -> int:
    """Report the optional parts present and what each enables; always exits 0."""
    checks: list[Check] = core_checks()
    for module in discover_command_modules():
        extra = getattr(module, "doctor_checks", None)
        if extra is not None:
            checks.extend(extra())

    def human() -> str:
        width = max(len(c.name) for c in checks)
        lines = [
            f"{'ok ' if c.ok else '-- '} {c.name:<{width}}  {c.detail}\n"
            f"    {'':<{width}}  enables: {c.enables}"
            for c in checks
        ]
        return "\n".join(lines)

    emit(args, checks, human)
    return 0


def build_parser(modules: Sequence[ModuleType] | None = None) -> argparse.ArgumentParser:
    """The ``cgvr`` parser with the commands of ``modules`` (default: every package's)."""
    parser = ArgumentParser(prog="cgvr", description=DESCRIPTION, formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"cgvr {cgvr.__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show full tracebacks (may be given anywhere)"
    )
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND")
    add_command(
        subparsers,
        "doctor",
        run_doctor,
        help="report which optional parts are present and what each enables",
    )
    for module in discover_command_modules() if modules is None else modules:
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args_list
    args_list = [a for a in args_list if a != "--debug"]
    parser = build_parser(command_modules_for(args_list))
    args = parser.parse_args(args_list)
    args.debug = debug
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(handler(args) or 0)
    except CgvrError as exc:
        if debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `cgvr ... | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0
    except Exception as exc:
        if debug:
            traceback.print_exc()
        print(
            f"error: internal failure ({type(exc).__name__}: {exc}); "
            "rerun with --debug for the traceback and please report it",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
