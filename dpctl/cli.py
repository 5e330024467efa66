"""The `dpctl` command line: a lazy group over the commands of `dpctl.commands`.

`COMMANDS` is the one table of the commands. The group imports a command's module only when
that command runs, so `dpctl --help` loads typer and this module only. Exit codes: see `HELP`.
"""

from __future__ import annotations

import gc
import importlib
import os
import signal
import sys
import traceback
from collections.abc import Callable
from typing import Annotated, Any, NamedTuple

import typer
import typer.core

from dpctl import __version__
from dpctl.commands.output import (
    STATE,
    TERMINATING,
    err,
    flush,
    paint,
    report_problems,
    use_colour,
)
from dpctl.errors import EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_PASS, InputError, Problem

__all__ = ["COMMANDS", "app", "command", "entry", "main", "paint", "process_defaults",
           "use_colour"]

HELP = f"""dpctl {__version__}: dynamic positioning of an underactuated marine
vehicle under current, with the hybrid controller of Panagou & Kyriakopoulos.

Exit codes:

0 all criteria passed; 1 a criterion failed (or a margin regressed against --baseline);
2 invalid input or usage; 3 internal error (rerun with --debug);
130/143 interrupted (SIGINT/SIGTERM).
"""


class CommandSpec(NamedTuple):
    """Where a command lives: `dpctl.commands.<module>.<function>`, and its help line."""

    module: str
    function: str
    help: str


#: every command of `dpctl`, in the order `dpctl --help` lists them
COMMANDS: dict[str, CommandSpec] = {
    "run": CommandSpec("run", "run", "Simulate scenarios, print verdicts, write "
                       "MCAP logs; exit 1 if any criterion fails."),
    "compare": CommandSpec("compare", "compare", "Compare two `dpctl run "
                           "--json` results; exit 1 if a margin regressed."),
    "validate": CommandSpec("validate", "validate", "Check scenario, sweep, "
                            "falsify, envelope and tune files; report every problem at once."),
    "schema": CommandSpec("schema", "schema", "Print a JSON Schema of dpctl's "
                          "files (or write all of them to a folder)."),
    "sweep": CommandSpec("sweep", "sweep", "Run a grid or Monte Carlo sweep; "
                         "print the pass rate and worst cases."),
    "report": CommandSpec("report", "report", "Recompute verdicts from MCAP "
                          "logs; write Markdown/HTML/JSON reports with figures."),
    "cache": CommandSpec("cache", "cache", "Show where the compiled kernel is "
                         "cached and how big it is; --clear empties it."),
    "falsify": CommandSpec("falsify", "falsify", "Search the adversary's choices "
                           "for a counterexample; exit 1 if one is found."),
    "envelope": CommandSpec("falsify", "envelope", "Per axis value, the largest "
                            "limit value that passes, by bracketing and bisection."),
    "tune": CommandSpec("tune", "tune", "Tune controller parameters against the "
                        "falsifier's worst cases; exit 1 if none hold."),
}


class PlainCommand(typer.core.TyperCommand):
    """A command whose usage line names its arguments as their metavars say (``PATH...``,
    ``FILE``), without typer's braces (``{PATH...}...``)."""

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for p in self.get_params(ctx):
            if p.param_type_name != "argument":
                continue
            label = p.metavar or str(p.name).upper()
            if p.nargs != 1 and not label.endswith("..."):
                label += "..."
            pieces.append(label if p.required else f"[{label}]")
        return pieces


def plain_help(cmd: Any) -> Any:
    """One help style on every command: a flag shows no value (``--help`` included), an
    argument shows its metavar only (no ``<path>`` or ``list[str]`` type after it)."""
    ctx = cmd.context_class(cmd, info_name=cmd.name)
    for p in [*cmd.params, cmd.get_help_option(ctx)]:
        if p is None:
            continue
        if getattr(p, "is_flag", False) and p.metavar is None:
            p.metavar = ""  # a flag takes no value: its help shows none
        elif p.param_type_name == "argument":
            p.display_type_rich = lambda ctx: None
    return cmd


def build_command(name: str, spec: CommandSpec) -> Any:
    """The click command of one entry of COMMANDS (its module imported now)."""
    fn = getattr(importlib.import_module(f"dpctl.commands.{spec.module}"), spec.function)
    one = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    one.command(name=name, cls=PlainCommand)(fn)
    return plain_help(typer.main.get_command(one))


class LazyGroup(typer.core.TyperGroup):
    """The `dpctl` group: commands from COMMANDS, each built on first use. Listing them (the
    group's help, completing a command name) shows the table's help lines and imports
    nothing."""

    _listing = False

    def list_commands(self, ctx: Any) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        spec = COMMANDS.get(cmd_name)
        if spec is None:
            return None
        if self._listing:
            return typer.core.TyperCommand(name=cmd_name, help=spec.help)
        if cmd_name not in self.commands:
            self.commands[cmd_name] = build_command(cmd_name, spec)
        return self.commands[cmd_name]

    def _as_listing(self, method: Callable[..., Any], *args: Any) -> Any:
        self._listing = True
        try:
            return method(*args)
        finally:
            self._listing = False

    def format_help(self, ctx: Any, formatter: Any) -> None:
        self._as_listing(super().format_help, ctx, formatter)

    def shell_complete(self, ctx: Any, incomplete: str) -> Any:
        return self._as_listing(super().shell_complete, ctx, incomplete)


app = typer.Typer(cls=LazyGroup, help=HELP, no_args_is_help=True, add_completion=True,
                  pretty_exceptions_enable=False)

def _version(value: bool) -> None:
    if value:
        typer.echo(f"dpctl {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="show tracebacks of errors")] = False,
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="print the version and exit")] = False,
) -> None:
    STATE["debug"] = debug


def command() -> Any:
    """The click group of `app`, as `main` runs it."""
    return plain_help(typer.main.get_command(app))


# -- entry point -----------------------------------------------------------------------------

def _on_sigterm(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def _install_signal_handlers() -> None:
    for sig in TERMINATING:
        signal.signal(sig, _on_sigterm)


def usage_problem(exc: Any) -> Problem:
    """A click usage error as a command-line Problem (``--out is required``)."""
    param = getattr(exc, "param", None)
    if type(exc).__name__ == "MissingParameter" and param is not None:
        opts = [o for o in getattr(param, "opts", []) if o.startswith("-")]
        name = max(opts, key=len) if opts else (param.metavar or str(param.name).upper())
        return Problem.usage(name, "is required")
    message = str(exc.format_message()).rstrip(".")
    return Problem.usage("", message[:1].lower() + message[1:])


def main(argv: list[str] | None = None) -> int:
    """Run the command line on `argv`; map errors to exit codes, never show a traceback unless
    --debug."""
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    _install_signal_handlers()
    try:
        returned = command()(args, standalone_mode=False, prog_name="dpctl")
        code = returned if isinstance(returned, int) else EXIT_PASS
    except InputError as exc:
        if debug:
            traceback.print_exc()
        report_problems(exc.problems)
        code = EXIT_INPUT
    except typer.Exit as exc:
        code = exc.exit_code
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else EXIT_INTERNAL
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    except Exception as exc:
        code = _other_error(exc, debug)
    if code == EXIT_INTERRUPTED:  # Ctrl-C, whether typer turned it into an exit code or not
        err("interrupted")
    flush(sys.stdout)
    return code


def _other_error(exc: Exception, debug: bool) -> int:
    """Exit code (and message) of an exception that is not an InputError."""
    if type(exc).__name__ == "NoArgsIsHelpError":
        exc.show()  # type: ignore[attr-defined]
        return EXIT_INPUT
    if isinstance(exc, typer.TyperException):  # click's (as typer vendors it) usage errors
        ctx = getattr(exc, "ctx", None)
        hint = f"try '{ctx.command_path} --help'" if ctx is not None else None
        report_problems([usage_problem(exc)], hint)
        return EXIT_INPUT
    if isinstance(exc, typer.Abort):
        return EXIT_INTERRUPTED
    if debug:
        traceback.print_exc()
    err(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)")
    return EXIT_INTERNAL


def process_defaults() -> None:
    """Environment defaults of a `dpctl` process (each kept when the environment sets it):
    one OpenBLAS thread (dpctl does no large BLAS work; idle threads cost each process and
    sweep worker ~0.1 s), no pydantic plugin search (it reads every package's entry points)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "1")


def entry() -> None:
    """The `dpctl` console script: `main`, then a normal interpreter exit (atexit handlers
    run; a closed pipe ends quietly). `gc.freeze` first: the last collections then skip
    numba's, LLVM's and pydantic's objects, 0.2-0.4 s (`benchmarks/bench_cli_exit.py`)."""
    process_defaults()
    code = main()
    flush(sys.stdout, sys.stderr)
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
