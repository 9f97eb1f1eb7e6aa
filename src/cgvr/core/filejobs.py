"""File jobs: a system's file command as a pure function (input file + parameters → output files).

Each system declares its file commands once, in its own ``cgvr.<system>.jobs`` module, as
:class:`FileJob` objects listed in a module-level ``JOBS``. ``cgvr batch`` runs them over folders,
globs and manifests (locally or on Ray), and the system's own single-file command is built from
the same job by :func:`add_file_command`: one option per :class:`Param` (type, default, help,
range, choices), checked by the same :meth:`Param.parse` and :meth:`FileJob.read_text_params` as
the batch checks them, so the two cannot drift apart. A command's extras that are not the
job's (``-o`` naming the output, ``--plot``, ``--sample``) are declared next to it; the work
itself is the job module's functions, which the job's ``run`` and the command's handler share.

A job's ``run(input_path, params, out_stem, progress)`` writes its outputs next to ``out_stem``
(``out_stem`` + a suffix, e.g. ``talk`` → ``talk.accents.json``), each atomically, and returns
their paths. It raises :class:`~cgvr.core.errors.InputError` for a bad input, with the message
the single-file command prints. It must not depend on the current directory or on global state.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cgvr.core.errors import InputError
from cgvr.core.io import read_text_limited
from cgvr.core.progress import ProgressFn

ParamType = type[int] | type[float] | type[str] | type[bool]
RunFn = Callable[[Path, dict[str, Any], Path, ProgressFn | None], list[Path]]

#: A text-or-file parameter names a file of at most this size (a transcript, say).
TEXT_PARAM_LIMIT = 16 << 20
#: A text-or-file value with one of these suffixes and no space is a file name, even when missing.
TEXT_SUFFIXES = frozenset({".txt", ".lab"})

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


@dataclass(frozen=True)
class Param:
    """One parameter of a file job: its name (``min_gap``), type, default and help.

    ``per_item`` parameters (a transcript, say) may differ from item to item: a manifest column
    of that name sets them. ``text_or_file`` marks a str parameter whose value may name a UTF-8
    text file (read by :meth:`FileJob.read_text_params` in the process that owns the files).
    """

    name: str
    type: ParamType
    default: Any
    help: str
    choices: tuple[Any, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None
    per_item: bool = False
    text_or_file: bool = False
    path: bool = False  # names a file: relative names resolve against the manifest's folder

    @property
    def option(self) -> str:
        """The command-line option: ``min_gap`` → ``--min-gap``."""
        return "--" + self.name.replace("_", "-")

    def parse(self, value: Any, where: str = "") -> Any:
        """``value`` (text from a command line or a manifest cell, or a Python value) checked
        and converted to this parameter's type; an InputError names the parameter otherwise."""
        at = f" ({where})" if where else ""
        if value is None or (isinstance(value, str) and value == "" and self.type is not str):
            return self.default
        try:
            if self.type is bool:
                if isinstance(value, bool):
                    out: Any = value
                elif str(value).strip().lower() in _TRUE:
                    out = True
                elif str(value).strip().lower() in _FALSE:
                    out = False
                else:
                    raise ValueError
            elif self.type is int:
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError
                out = int(str(value).strip()) if isinstance(value, str) else int(value)
            elif self.type is float:
                out = float(value)
                if out != out or out in (float("inf"), float("-inf")):
                    raise ValueError
            else:
                out = str(value)
        except (TypeError, ValueError):
            kind = {bool: "true or false", int: "a whole number", float: "a number"}.get(
                self.type, "text"
            )
            raise InputError(f"parameter {self.name}{at}: expected {kind}, got {value!r}") from None
        if self.choices is not None and out not in self.choices:
            valid = ", ".join(map(str, self.choices))
            raise InputError(f"parameter {self.name}{at}: {out!r} is not one of {valid}")
        if self.minimum is not None and out < self.minimum:
            raise InputError(
                f"parameter {self.name}{at}: {out} is below the minimum {self.minimum}"
            )
        if self.maximum is not None and out > self.maximum:
            raise InputError(
                f"parameter {self.name}{at}: {out} is above the maximum {self.maximum}"
            )
        return out


@dataclass(frozen=True)
class FileJob:
    """A system's file command as a batchable job (see the module docstring)."""

    name: str
    summary: str
    run: RunFn
    input_suffixes: tuple[str, ...]
    output_suffixes: tuple[str, ...] | Callable[[dict[str, Any]], tuple[str, ...]]
    params: tuple[Param, ...] = ()
    num_cpus: float = 1.0
    num_gpus: float = 0.0
    system: str = ""
    notes: str = ""
    #: Run once in each batch worker before its first item (imports, models, caches), so that
    #: start-up is paid while the driver plans and not by the first item of every worker.
    warmup: Callable[[], None] | None = None
    _by_name: dict[str, Param] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._by_name.update({p.name: p for p in self.params})

    def param(self, name: str) -> Param:
        """The parameter ``name`` (dashes or underscores); an InputError lists the valid ones."""
        key = name.strip().replace("-", "_")
        if key not in self._by_name:
            valid = ", ".join(p.name for p in self.params) or "none"
            raise InputError(
                f"job {self.name!r} has no parameter {name!r}; its parameters: {valid}"
            )
        return self._by_name[key]

    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self.params}

    def resolve(self, given: Mapping[str, Any], where: str = "") -> dict[str, Any]:
        """Defaults overridden by ``given`` (names checked, values parsed)."""
        out = self.defaults()
        for key, value in given.items():
            p = self.param(key)
            out[p.name] = p.parse(value, where)
        return out

    def read_text_params(self, params: dict[str, Any], base: Path | None = None) -> dict[str, Any]:
        """``params`` with every ``text_or_file`` value that names an existing file replaced by
        that file's text, and every ``path`` value made absolute (relative names resolve against
        ``base``, a manifest's folder)."""
        out = dict(params)
        for p in self.params:
            value = out.get(p.name)
            if p.path and isinstance(value, str) and value.strip() and base is not None:
                candidate = Path(value).expanduser()
                if not candidate.is_absolute() and (base / candidate).exists():
                    out[p.name] = str((base / candidate).resolve())
                continue
            if not p.text_or_file or not isinstance(value, str) or not value.strip():
                continue
            if "\n" in value or len(value) > 4096:
                continue
            path = Path(value)
            if not path.is_absolute() and base is not None:
                path = base / path
            try:
                is_file = path.is_file()
            except OSError:
                is_file = False
            if is_file:
                out[p.name] = read_text_limited(path, TEXT_PARAM_LIMIT, what=p.name).strip()
            elif path.suffix.lower() in TEXT_SUFFIXES and " " not in value:
                raise InputError(f"{value}: no such {p.name} file; check the path")
        return out

    def output_names(self, stem: str, params: dict[str, Any]) -> list[str]:
        """The files one item with these (resolved) parameters writes."""
        suffixes = self.output_suffixes
        if callable(suffixes):
            suffixes = suffixes(params)
        return [stem + s for s in suffixes]

    def accepts(self, path: Path) -> bool:
        name = path.name.lower()
        return any(name.endswith(s) for s in self.input_suffixes)


#: A file command's handler: the parsed arguments and the job's parameters, resolved and checked.
FileHandler = Callable[[argparse.Namespace, dict[str, Any]], int | None]


def _param_help(p: Param) -> str:
    bits = []
    if p.default is not None and p.type is not bool and p.default != "":
        bits.append(f"default: {p.default}")
    if p.minimum is not None:
        bits.append(f"min {p.minimum:g}")
    if p.maximum is not None:
        bits.append(f"max {p.maximum:g}")
    if p.type is bool:
        bits.append("default: on" if p.default else "default: off")
    return p.help + (f" ({', '.join(bits)})" if bits else "")


def add_param_arguments(
    parser: argparse.ArgumentParser,
    params: Sequence[Param],
    *,
    flags: Mapping[str, Sequence[str]] | None = None,
    negations: Mapping[str, str] | None = None,
) -> None:
    """One command-line option per parameter (``min_gap`` → ``--min-gap``; a bool gets
    ``--x/--no-x``), with ``flags`` as extra spellings (``{"transcript": ("-t",)}``) and
    ``negations`` as extra switches that turn a bool off (``{"recognize": "--no-phones"}``).

    An option not given stays absent from the namespace (``argparse.SUPPRESS``), so a handler
    can tell "left at the default" from "given" (:func:`given`)."""
    flags = flags or {}
    negations = negations or {}
    for p in params:
        names = [p.option, *flags.get(p.name, ())]
        if p.type is bool:
            parser.add_argument(*names, dest=p.name, action=argparse.BooleanOptionalAction,
                                default=argparse.SUPPRESS, help=_param_help(p))  # fmt: skip
            if p.name in negations:
                parser.add_argument(negations[p.name], dest=p.name, action="store_false",
                                    default=argparse.SUPPRESS,
                                    help=f"the same as --no-{p.option[2:]}")  # fmt: skip
            continue
        parser.add_argument(
            *names,
            dest=p.name,
            type=p.type,
            choices=p.choices,
            default=argparse.SUPPRESS,
            metavar=None if p.choices else p.name.upper().split("_")[-1],
            help=_param_help(p),
        )


def given(args: argparse.Namespace, name: str) -> bool:
    """Whether the option of parameter ``name`` was on the command line."""
    return name in vars(args)


def params_from_args(
    args: argparse.Namespace, job: FileJob, params: Sequence[Param] | None = None
) -> dict[str, Any]:
    """The job's parameters from a command line, checked exactly as ``cgvr batch`` checks them:
    defaults overridden by the options given (:meth:`FileJob.resolve`, the message naming the
    parameter and its option), then text-or-file values read and paths resolved against the
    current folder (:meth:`FileJob.read_text_params`, as batch does for inputs not from a
    manifest)."""
    out = job.defaults()
    for p in params if params is not None else job.params:
        if given(args, p.name):
            out[p.name] = p.parse(getattr(args, p.name), p.option)
    return job.read_text_params(out, Path.cwd())


def add_file_command(
    subparsers: argparse._SubParsersAction,
    job: FileJob,
    handler: FileHandler,
    *,
    name: str | None = None,
    help: str | None = None,
    description: str = "",
    input_help: str = "",
    input_metavar: str = "input",
    input_optional: bool = False,
    input_many: bool = False,
    input_option: str | None = None,
    leading: Sequence[str] = (),
    omit: Sequence[str] = (),
    flags: Mapping[str, Sequence[str]] | None = None,
    negations: Mapping[str, str] | None = None,
    json_output: bool = True,
) -> argparse.ArgumentParser:
    """A system's single-file command built from its :class:`FileJob` (the one definition the
    command and ``cgvr batch`` share): the input (a positional ``input_metavar``, or the option
    ``input_option``), one option per parameter (:func:`add_param_arguments`; the ``omit`` ones
    are set by the command from its own options, e.g. a format taken from ``-o``'s extension),
    and a handler called as ``handler(args, params)`` with the parameters resolved and checked as
    batch checks them. The input lands in ``args.input`` (a Path, or None when optional and not
    given; with ``input_many``, a list of Paths, possibly empty, for a command that also takes
    several files or a folder). ``leading`` names parameters taken as positional arguments
    before the input, in that order (``cgvr ar track REFERENCE VIDEO``: the job's ``reference``
    parameter, then its input); each is required and checked by its :meth:`Param.parse` like an
    option. Returns the parser, for the command-only extras (``-o``, ``--plot``, ``--sample``)."""
    from cgvr.core.command import add_command

    parser = add_command(
        subparsers,
        name or job.name,
        lambda args: None,
        help=help or job.summary,
        description=description or job.summary,
        json_output=json_output,
    )
    first = [job.param(n) for n in leading]
    for p in first:
        parser.add_argument(p.name, metavar=p.name, help=_param_help(p))
    kinds = "/".join(s.lstrip(".") for s in job.input_suffixes)
    text = input_help or f"the input file ({kinds})"
    if input_option is not None:
        parser.add_argument(input_option, dest="input", type=Path, default=argparse.SUPPRESS,
                            metavar=input_metavar.upper(), help=text)  # fmt: skip
    elif input_many:
        parser.add_argument("input", type=Path, nargs="*", metavar=input_metavar, help=text)
    else:
        # (an optional positional's default goes through ``type``: None, not SUPPRESS)
        parser.add_argument("input", type=Path, nargs="?" if input_optional else None,
                            default=None, metavar=input_metavar, help=text)  # fmt: skip
    skip = set(omit) | set(leading)
    shown = [p for p in job.params if p.name not in skip]
    add_param_arguments(parser, shown, flags=flags, negations=negations)

    def run(args: argparse.Namespace) -> int | None:
        args.input = getattr(args, "input", None)  # (no "default: None" in the help)
        return handler(args, params_from_args(args, job, [*first, *shown]))

    parser.set_defaults(handler=run, file_job=job.name)
    return parser


__all__ = [
    "FileHandler",
    "FileJob",
    "Param",
    "add_file_command",
    "add_param_arguments",
    "given",
    "params_from_args",
]
