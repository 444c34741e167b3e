"""The `eospp` command line (SPEC §7): one module per command, `options` for what they share.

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


def build_parser() -> CliParser:
    from eospp.cli import animate, bench, compare, reproduce, run, scenarios

    parser = CliParser(prog="eospp", description="Evolutionary online swarm path planning.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", parser_class=CliParser, metavar="COMMAND")
    for command in (run, animate, bench, scenarios, reproduce, compare):
        command.add_parser(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM (how schedulers and service managers stop a job), raised where Ctrl-C would
    be: every path that records and cleans up after a Ctrl-C does so after a SIGTERM too."""


class _TerminationHandler:
    """While installed, the first SIGTERM raises `Terminated` in the main thread; later
    ones are ignored, so that the record is finished (SIGKILL still ends the process)."""

    def __init__(self) -> None:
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
            signal.signal(signal.SIGTERM, self.previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (130 after Ctrl-C, 143 after SIGTERM,
    what was recorded written either way). As the program (argv None: `eospp`, `python -m
    eospp`), Ctrl-C is ignored once the command has returned: everything is written, and a
    KeyboardInterrupt raised between here and the interpreter's exit would end the process
    by SIGINT instead of by its exit status."""
    with _TerminationHandler() as termination:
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


def _interrupt_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt among the causes and contexts of `exc`, if any."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _main(argv: Sequence[str] | None) -> int:
    from eospp.experiments.executors import ExecutorError
    from eospp.experiments.runner import SweepError
    from eospp.planners.base import PlannerUnavailable
    from eospp.scenario import ScenarioError

    try:
        parser = build_parser()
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
    except (UsageError, ScenarioError, PlannerUnavailable, SweepError,
            ExecutorError) as exc:
        print(f"eospp: error: {terminal_safe(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:
        # The reader went away (`| head`): end quietly, as `git log | head` does, and keep
        # Python from reporting the pipe again when it flushes stdout at exit.
        _silence_stdout()
        return EXIT_OK
    except OSError as exc:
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
    except KeyboardInterrupt:
        print("eospp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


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
