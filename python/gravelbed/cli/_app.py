"""The typer app, the two consoles and the one error path of every command.

Errors that are the user's (bad input, an impossible scenario, an engine refusing) leave as one red line on
stderr (no traceback) and exit status 2, whichever command raised them: every command body runs through
:func:`guard`.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Annotated, NoReturn, TypeVar

import typer
from rich.console import Console
from rich.markup import escape

__all__ = ["app", "err_console", "out_console", "fail", "fail_with", "guard", "guarded", "out", "main"]

T = TypeVar("T")


def _command_line_errors() -> tuple[type[Exception], ...]:
    """The exception classes of typer's command-line parsing: its own (``typer.TyperException``, the base of
    the click it vendors since 0.20-ish) and click's (older typer, which used the installed click)."""
    found: list[type[Exception]] = []
    if hasattr(typer, "TyperException"):
        found.append(typer.TyperException)
    try:
        import click
    except ImportError:  # pragma: no cover - typer without click
        pass
    else:
        found.append(click.ClickException)
    return tuple(found)


class _OneLineTyper(typer.Typer):
    """The typer app whose own errors on the command line (a value outside an option's range, a value of the
    wrong type, a missing argument, an unknown option or command) leave as one line on stderr with exit
    status 2, as every other user error does, instead of click's usage line, hint and error box. ``gravelbed``
    (or a command group) alone still prints its help; a caller that passes ``standalone_mode`` gets typer's
    own behaviour."""

    def __call__(self, *args, **kwargs):
        if "standalone_mode" in kwargs:
            return super().__call__(*args, **kwargs)
        try:
            rv = super().__call__(*args, standalone_mode=False, **kwargs)
        except typer.Abort:
            err_console.print("[bold red]error:[/] interrupted", highlight=False)
            raise SystemExit(2) from None
        except _command_line_errors() as e:
            if type(e).__name__ == "NoArgsIsHelpError":  # no arguments: typer has printed the help page
                raise SystemExit(getattr(e, "exit_code", 2)) from None
            ctx = getattr(e, "ctx", None)
            where = f" (see {ctx.command_path} --help)" if ctx is not None else ""
            err_console.print(
                f"[bold red]error:[/] {escape(e.format_message())}{escape(where)}",
                highlight=False,
                soft_wrap=True,
            )
            raise SystemExit(getattr(e, "exit_code", 2)) from None
        raise SystemExit(rv if isinstance(rv, int) else 0)


app = _OneLineTyper(
    name="gravelbed",
    help="Porosity of gravel beds: DEM packing, cross-sections and a fast surrogate.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# soft_wrap: a line longer than the terminal (a path, a message) is printed whole, never broken at the
# console width; tables still lay themselves out to the width (80 columns when stdout is not a terminal)
err_console = Console(stderr=True, soft_wrap=True)
out_console = Console(soft_wrap=True)

# errors that are the user's (bad input, impossible scenario, engine refusing) -> one clean line, exit 2
_USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError, RuntimeError)


def fail(msg: str) -> NoReturn:
    """Print ``error: msg`` (rich markup allowed in ``msg``) on stderr and exit with status 2."""
    err_console.print(f"[bold red]error:[/] {msg}", highlight=False, markup=True, soft_wrap=True)
    raise typer.Exit(2)


def fail_with(e: BaseException) -> NoReturn:
    """:func:`fail` with the text of an exception (printed as it is, no markup). A folder that cannot be
    made because a file holds its name (``-o afile`` for an output folder) says so: the bare
    ``[Errno 17] File exists`` did not."""
    name = getattr(e, "filename", None)
    if isinstance(e, FileExistsError | NotADirectoryError) and name:
        blocker = next((p for p in (Path(name), *Path(name).parents) if p.is_file()), None)
        if blocker is not None:
            fail(escape(f"{blocker}: is a file, where a folder is needed (an output folder, -o {name})"))
    from pydantic import ValidationError

    if isinstance(e, ValidationError):  # pydantic's multi-line report
        errs = e.errors()
        parts = [
            f"{'.'.join(str(x) for x in er.get('loc', ())) or 'input'}: {er.get('msg', '')}"
            for er in errs[:3]
        ]
        more = f" (and {len(errs) - 3} more)" if len(errs) > 3 else ""
        fail(escape(f"{getattr(e, 'title', 'input')}: {'; '.join(parts)}{more}"))
    fail(escape(str(e) or type(e).__name__))


#: Parameters of the commands that name what they write: every other path parameter is an input.
OUTPUT_PARAMETERS = frozenset({"output", "outdir", "figure", "json_out", "statistics", "plot", "csv"})


def input_paths(params: dict[str, object]) -> list[Path]:
    """The path-valued parameters of a command (a path or a list of paths) that are not outputs."""
    paths: list[Path] = []
    for name, v in params.items():
        if name in OUTPUT_PARAMETERS:
            continue
        paths.extend(p for p in (v if isinstance(v, list | tuple) else [v]) if isinstance(p, Path))
    return paths


def guard(
    fn: Callable[[], T],
    *,
    also: tuple[type[BaseException], ...] = (),
    inputs: Iterable[Path | str | None] = (),
    interrupted: str = "interrupted: nothing was replaced (each output is written only when it is complete)",
) -> T:
    """Run ``fn()``; turn the user's errors (and those in ``also``) into one red line and exit status 2,
    and Ctrl-C into ``error: interrupted`` (the command's own hint: how to resume, where that is possible).
    While it runs the files ``inputs`` cannot be written (gravelbed.io.atomic.protect_inputs): an output
    named like an input is refused instead of replacing it."""
    from ..io.atomic import protect_inputs

    try:
        with protect_inputs(inputs):
            return fn()
    except typer.Exit:
        raise
    except KeyboardInterrupt:
        fail(interrupted)
    except _USER_ERRORS + also as e:
        fail_with(e)


def guarded(cb: Callable[..., T]) -> Callable[..., T]:
    """``cb`` run through :func:`guard` (for a command whose body raises the user's errors directly)."""

    @functools.wraps(cb)
    def run(*args, **kwargs):
        return guard(lambda: cb(*args, **kwargs), inputs=input_paths(kwargs))

    return run


def tidy_output_paths() -> None:
    """Give every command its output paths (:data:`OUTPUT_PARAMETERS`) through
    :func:`gravelbed.io.paths.output_path`: ``-o sub/../pack2`` writes ``pack2`` and makes no folder
    ``sub`` (it left an empty one behind)."""
    groups = [app, *(g.typer_instance for g in app.registered_groups if g.typer_instance is not None)]
    for group in groups:
        for info in group.registered_commands:
            if info.callback is not None:
                info.callback = _with_tidy_outputs(info.callback)


def _with_tidy_outputs(cb: Callable[..., T]) -> Callable[..., T]:
    @functools.wraps(cb)
    def run(*args, **kwargs):
        from ..io.paths import output_path

        for name in OUTPUT_PARAMETERS & kwargs.keys():
            if isinstance(kwargs[name], Path):
                kwargs[name] = output_path(kwargs[name])
        return cb(*args, **kwargs)

    return run


def out(msg: str) -> None:
    """One line on stdout, printed as it is (no markup, no highlighting): the ``log`` of domain calls."""
    out_console.print(msg, highlight=False, markup=False)


def one_line_summaries() -> None:
    """Give every command without a ``short_help`` the first paragraph of its docstring on one line: the
    listing of ``gravelbed --help`` would otherwise keep the docstring's line breaks."""
    for info in app.registered_commands:
        doc = info.callback.__doc__ if info.callback is not None else None
        if info.short_help is None and doc:
            info.short_help = " ".join(inspect.cleandoc(doc).split("\n\n")[0].split())


def _version(value: bool) -> None:
    if value:
        from .._version import __version__

        print(f"gravelbed {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = False,
) -> None:
    """Porosity of gravel beds: DEM packing, cross-sections and a fast surrogate."""


def main() -> None:  # pragma: no cover - `python -m gravelbed.cli`
    try:
        app()
    except KeyboardInterrupt:  # outside a command (argument parsing): same one line
        err_console.print("[bold red]error:[/] interrupted", highlight=False)
        raise SystemExit(2) from None
