"""The `eospp` command line (docs/model.md, Interfaces): one module per command, `options` for what
they share.

Nothing in the library imports this package. Library code raises its own exceptions
(`ScenarioError`, `SweepError`, `ExecutorError`, `PlannerUnavailable` (and its `NotApplicable`), or
`UsageError` from the options here); `main` maps each to one line on stderr and an exit
status, in one place.

Exit status: 0 when the command completed (whatever a run's outcome), 2 on bad input with
one line on stderr naming the problem, 130 when interrupted by Ctrl-C and 143 when stopped by
SIGTERM (what was recorded is written either way).
"""

from __future__ import annotations

import errno
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from eospp.cli.options import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    EXIT_USAGE,
    CliParser,
    UsageError,
    terminal_safe,
)

EXIT_OUTPUT = 1  # standard output could not be written (a full disk), not bad input


#: The commands, in the order `eospp --help` lists them: each a module of this package with
#: `HELP` (its one line there) and `add_parser(sub)`.
COMMANDS = ("run", "fly", "agent", "animate", "bench", "scenarios", "planners", "reproduce",
            "compare")


def build_parser(argv: Sequence[str] | None = None) -> CliParser:
    """The parser of `argv` (default: the process's arguments). Only the command named in
    `argv` gets its options, whose choices and defaults come from the library; the others
    are listed by their `HELP` line alone, so `eospp --help` and a command's usage errors
    import only what that command needs."""
    import importlib

    chosen = _command_in(sys.argv[1:] if argv is None else argv)
    parser = CliParser(prog="eospp", description="Evolutionary online swarm path planning.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", parser_class=CliParser, metavar="COMMAND")
    for name in COMMANDS:
        command = importlib.import_module(f"eospp.cli.{name}")
        if name == chosen:
            command.add_parser(sub)
        else:
            sub.add_parser(name, help=command.HELP)
    return parser


def _command_in(argv: Sequence[str]) -> str | None:
    """The command `argv` names: its first word not an option (the top level's options,
    --help and --version, take no value)."""
    return next((word for word in argv if not word.startswith("-")), None)


class Terminated(KeyboardInterrupt):
    """SIGTERM (how schedulers and service managers stop a job), raised where Ctrl-C would
    be: every path that records and cleans up after a Ctrl-C does so after a SIGTERM too."""


class _TerminationHandler:
    """While installed, the first SIGTERM raises `Terminated` in the main thread; later
    ones are ignored, so that the record is finished (SIGKILL still ends the process).
    `to_the_end`: once one was received they stay ignored after it is removed too, through
    the interpreter's exit (the program: a second SIGTERM there ended the process by the
    signal, -15, instead of its exit status 143)."""

    def __init__(self, to_the_end: bool = False) -> None:
        self.to_the_end = to_the_end
        self.received = False
        self.installed = False
        self.previous: Any = signal.SIG_DFL

    def __call__(self, signum: int, frame: Any) -> None:
        if self.received:
            return
        self.received = True
        raise Terminated

    def __enter__(self) -> _TerminationHandler:
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, self)
            self.previous = signal.SIG_DFL if previous is None else previous  # None: set in C
            self.installed = True
        return self

    def __exit__(self, *exc: object) -> None:
        if self.installed:
            signal.signal(signal.SIGTERM, signal.SIG_IGN if self.received and self.to_the_end
                          else self.previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (130 after Ctrl-C, 143 after SIGTERM,
    what was recorded written either way). As the program (argv None: `eospp`, `python -m
    eospp`), Ctrl-C is ignored once the command has returned: everything is written, and a
    KeyboardInterrupt raised between here and the interpreter's exit would end the process
    by SIGINT instead of by its exit status."""
    with _TerminationHandler(to_the_end=argv is None) as termination:
        try:
            try:
                code = _main(argv)
            finally:
                if argv is None and threading.current_thread() is threading.main_thread():
                    signal.signal(signal.SIGINT, signal.SIG_IGN)
        except KeyboardInterrupt as exc:  # also during the imports of _main
            print("eospp: " + ("terminated" if isinstance(exc, Terminated) else "interrupted"),
                  file=sys.stderr)
            code = EXIT_INTERRUPTED
        except ImportError as exc:
            # A Ctrl-C landing inside a compiled module's initialisation (scipy's HiGHS
            # bindings) surfaces as "ImportError: initialization failed" caused by it.
            if _interrupt_behind(exc) is None:
                raise
            print("eospp: interrupted", file=sys.stderr)
            code = EXIT_INTERRUPTED
        if termination.received and code == EXIT_INTERRUPTED:
            code = EXIT_TERMINATED  # a command that handled the interruption said 130
        # A KeyboardInterrupt that passed through code compiled from a string (exec of a
        # source string, as dataclasses and numba do while importing) leaves CPython's "unhandled
        # KeyboardInterrupt" flag set though it was caught, and under `python -m eospp`
        # CPython would then end the process by SIGINT instead of this exit status. CPython
        # clears the flag at the start of every exec of a string (tests/test_interrupt.py).
        exec("pass")
    return code


def _interrupt_behind(exc: BaseException | None) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt among the causes and contexts of `exc`, if any."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


# The library's errors of bad input, by module and class: each is reported as one line, exit
# status 2. A module not imported yet raised none of them, so none is imported to check.
_INPUT_ERRORS = (("eospp.scenario.errors", "ScenarioError"),
                 ("eospp.planners.errors", "PlannerUnavailable"),
                 ("eospp.experiments.request", "SweepError"),
                 ("eospp.experiments.executors", "ExecutorError"),
                 ("eospp.results.files", "FolderRefused"))


def _is_input_error(exc: BaseException) -> bool:
    if isinstance(exc, UsageError):
        return True
    return any(module in sys.modules and isinstance(exc, getattr(sys.modules[module], name))
               for module, name in _INPUT_ERRORS)


def _main(argv: Sequence[str] | None) -> int:
    try:
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        if args.version:
            from eospp import __version__

            print(f"eospp {__version__}")
        elif args.command is None:
            parser.print_help()
            return EXIT_USAGE
        else:
            code = int(args.func(args))
            sys.stdout.flush()  # a closed pipe shows here, inside the handlers below
            return code
        sys.stdout.flush()
        return EXIT_OK
    except Exception as exc:
        if _is_input_error(exc):
            print(f"eospp: error: {terminal_safe(exc)}", file=sys.stderr)
            return EXIT_USAGE
        output_code = _output_error(exc)
        if output_code is None:
            raise
        return output_code
    except KeyboardInterrupt:
        print("eospp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _output_error(exc: Exception) -> int | None:
    """The exit status of a closed pipe (0), a full standard output (1) or an output path
    that cannot be written (2), after its one line on stderr; None for any other exception."""
    if isinstance(exc, BrokenPipeError):
        # The reader went away (`| head`): end quietly, as `git log | head` does, and keep
        # Python from reporting the pipe again when it flushes stdout at exit.
        _silence_stdout()
        return EXIT_OK
    if not isinstance(exc, OSError):
        return None
    if exc.filename is None and (exc.errno in _OUTPUT_ERRNOS or _is_stdout_error()):
        _silence_stdout()
        print(f"eospp: error: cannot write standard output ({exc.strerror or exc})",
              file=sys.stderr)
        return EXIT_OUTPUT
    # an output path that cannot be written
    where = f": {exc.filename}" if exc.filename else ""
    print(f"eospp: error: {terminal_safe(exc.strerror or exc)}{terminal_safe(where)}",
          file=sys.stderr)
    return EXIT_USAGE


# An unnamed write that fails with one of these is standard output's (eospp's own files are
# written by results.storage, whose errors name the file).
_OUTPUT_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO)


def _is_stdout_error() -> bool:
    """Does standard output refuse writes now (a full device)?"""
    try:
        sys.stdout.flush()
    except OSError:
        return True
    return False


def _silence_stdout() -> None:
    """Point stdout at /dev/null, dropping what could not be written."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
