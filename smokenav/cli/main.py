"""``smokenav``: entry point, subcommand registry and error handling.

Exit codes: 0 success, 1 failure (bad input, missing data), 2 usage error.
Errors caused by input print one line, ``smokenav: error: ...``, and no traceback.
"""

from __future__ import annotations

import argparse
import sys
import threading
import warnings
from collections.abc import Sequence
from typing import TextIO

from smokenav import __version__
from smokenav.core.errors import LogWarning, SmokenavError, UsageError

from . import (bench_cmd, datasets_cmd, diagnose_cmd, filter_cmd, graph_cmd, halves_cmd, log_cmd, plugins_cmd, run_cmd,
               score_cmd, simulate_cmd, validate_cmd)

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="smokenav",
        description="Benchmark suite for 2D laser SLAM: logs, mappers, metrics, reports.",
    )
    parser.add_argument("--version", action="version", version=f"smokenav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    datasets_cmd.register(sub)
    log_cmd.register(sub)
    simulate_cmd.register(sub)
    score_cmd.register(sub)
    run_cmd.register(sub)
    filter_cmd.register(sub)
    plugins_cmd.register(sub)
    bench_cmd.register(sub)
    graph_cmd.register(sub)
    diagnose_cmd.register(sub)
    validate_cmd.register(sub)
    halves_cmd.register(sub)
    return parser


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: TextIO | None = None, line: str | None = None) -> None:
    print(f"smokenav: warning: {message}", file=sys.stderr)


def _stacks_on_sigusr1() -> None:
    """`kill -USR1 PID` prints every thread's stack to stderr: what a stuck command is waiting on."""
    import faulthandler
    import signal

    if hasattr(signal, "SIGUSR1") and threading.current_thread() is threading.main_thread():
        try:
            faulthandler.register(signal.SIGUSR1, all_threads=True)
        except (ValueError, OSError, AttributeError):  # stderr without a file descriptor (captured, embedded)
            pass


def main(argv: Sequence[str] | None = None) -> int:
    _stacks_on_sigusr1()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    old = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", LogWarning)
            warnings.showwarning = _show_warning
            return int(args.func(args) or EXIT_OK)
    except UsageError as exc:
        print(f"smokenav: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SmokenavError as exc:
        print(f"smokenav: error: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print("smokenav: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK
    finally:
        warnings.showwarning = old


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
