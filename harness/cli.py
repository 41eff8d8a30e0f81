"""Command line: python -m harness [--debug] <command> ...

Each command lives in its own module, which exposes `register(subparsers)`; the list below is the only
place that names them. Parsing stays light: the command modules import nothing but argparse and the
standard library at module level (numpy, pandas, matplotlib, scipy and fmpy are imported inside each
command's `run`), so `--help` answers at once.

Errors: a refused input (ValueError, OSError, RuntimeError: the harness's CrossCheckError, FmuError,
FmuFileError, KernelError, ...) ends the command with one line `error: ...` on stderr and exit code 2;
`--debug` shows the Python traceback instead.
"""
from __future__ import annotations

import argparse
import importlib
import io
import os
import sys

from harness.commands.common import EXIT_BAD_INPUT, EXIT_CODES, EXIT_INTERNAL, EXIT_INTERRUPTED

COMMAND_MODULES: list[str] = [
    "harness.commands.simulate",
    "harness.commands.manifold",
    "harness.commands.validate",
    "harness.commands.record",
    "harness.commands.demo",
    "harness.commands.explore",
    "harness.commands.reference",
    "harness.commands.fit_tires",
    "harness.commands.import_trace",
    "harness.commands.calibrate",
]



class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions and epilogs as written; every option's help ends with its default, unless the help
    text already states it or there is none to state (None, False, suppressed)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if ("default" in text or default is None or default is False or default is argparse.SUPPRESS
                or default == [] or not action.option_strings):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else str(default)
        shown = shown.replace("%", "%%")  # the help text is %-formatted by argparse
        return f"{text} (default: {shown})" if text else f"(default: {shown})"


class Parser(argparse.ArgumentParser):
    """argparse with the harness's help layout, a `--debug` option on every (sub)command and one-line
    usage errors (exit code 2)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        self.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                          help="on an error, show the Python traceback instead of the one-line message")

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"error: {self.prog}: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="python -m harness", epilog=EXIT_CODES,
                    description="LT-CAR FMU validation harness: co-simulation against reference traces, the equilibrium\n"
                                "manifold (Section III of the paper), PRONTO trajectory exploration (Section IV).\n"
                                "`python -m harness COMMAND --help` describes each command.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def one_line(exc: BaseException) -> str:
    """The error's message on one line; an OSError names its file and the system's reason."""
    if isinstance(exc, OSError) and exc.strerror:
        where = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f is not None)
        text = f"{where}: {exc.strerror}" if where else exc.strerror
    else:
        text = str(exc) or type(exc).__name__
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


class ReaderTolerantOutput(io.TextIOBase):
    """Standard output that a reader closing early (`... | head`) cannot break: from the first broken pipe
    on, further output is dropped and the command goes on to write its files (a closed pipe must not cost
    the results); the descriptor is pointed at the null device so that the interpreter's last flush is
    quiet too."""

    def __init__(self, stream) -> None:
        super().__init__()
        self._stream = stream
        self.reader_closed = False

    def write(self, text: str) -> int:
        if not self.reader_closed:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._drop()
        return len(text)

    def flush(self) -> None:
        if not self.reader_closed:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._drop()

    def _drop(self) -> None:
        self.reader_closed = True
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._stream.fileno())
            os.close(null)
        except (OSError, ValueError, io.UnsupportedOperation):   # not a real descriptor (e.g. captured)
            pass

    def isatty(self) -> bool:
        return self._stream.isatty()

    def fileno(self) -> int:
        return self._stream.fileno()

    @property
    def encoding(self):  # type: ignore[override]
        return getattr(self._stream, "encoding", "utf-8")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    debug = bool(getattr(args, "debug", False))
    stdout = sys.stdout
    sys.stdout = ReaderTolerantOutput(stdout)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        if debug:
            raise
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (ValueError, OSError, RuntimeError) as exc:  # FileNotFoundError is an OSError; FmuError a RuntimeError
        if debug:
            raise
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:
        if debug:
            raise
        print(f"internal error: {type(exc).__name__}: {one_line(exc)} (a bug in the harness: rerun with --debug "
              f"for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        sys.stdout.flush()
        sys.stdout = stdout
