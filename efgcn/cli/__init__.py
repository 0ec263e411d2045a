"""`efgcn` command line: one entry point, one sub-command per job (docs/cli.md).

Conventions: results on stdout, warnings and errors on stderr. Exit codes: 0 ok; 1 an error
the user can fix (bad input, a failed check: one `efgcn: error: ...` line); 2 command-line
usage (argparse); 3 an internal error (a bug: one line, EFGCN_DEBUG=1 shows the traceback);
130 interrupted (Ctrl-C); 141 stdout closed early (`efgcn ... | head`), silently, as a
program killed by SIGPIPE reports it.
"""
from __future__ import annotations

import argparse
import os
import sys

from efgcn.cli import (bench, board, bundle, config, data, estimate, events, golden,
                       import_reference, plots, run, show, sim, train)

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3
EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 130, 141          # 128 + SIGINT, 128 + SIGPIPE

# Order of the groups in `efgcn --help`.
GROUPS = (config, events, golden, bench, run, sim, board, estimate, train, show, plots, data,
          bundle, import_reference)


def build_parser() -> argparse.ArgumentParser:
    from efgcn import __version__
    p = argparse.ArgumentParser(prog="efgcn", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"efgcn {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True)
    for group in GROUPS:
        group.register(sub)
    return p


def error_message(exc: BaseException) -> str:
    """One line for an error the user caused."""
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    if isinstance(exc, KeyError) and len(exc.args) == 1 and isinstance(exc.args[0], str):
        return exc.args[0]                       # str(KeyError) would quote the message
    return " ".join(str(exc).split()) or type(exc).__name__


def _silence_stdout() -> None:
    """After a broken pipe: send the rest of stdout to devnull, so the interpreter's final
    flush does not complain again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def main(argv: list[str] | None = None) -> int:
    from efgcn._optional import EXTRAS, MissingDependency, hint
    debug = bool(os.environ.get("EFGCN_DEBUG"))
    args = None
    try:
        args = build_parser().parse_args(argv)
        rc = int(args.func(args) or 0)
        sys.stdout.flush()                       # a broken pipe shows here, not at exit
        return rc
    except SystemExit:                           # argparse: --help, --version, usage errors
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            _silence_stdout()
        raise
    except KeyboardInterrupt:
        if debug:
            raise
        print("efgcn: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except ModuleNotFoundError as exc:
        # an optional dependency a command imports directly: name the extra that installs it
        if debug:
            raise
        if (exc.name or "").split(".")[0] not in EXTRAS:
            return _internal_error(exc)
        what = "efgcn " + " ".join(filter(None, (getattr(args, "cmd", None),
                                                   getattr(args, "sub", None))))
        print(f"efgcn: error: {hint(exc.name, what)}", file=sys.stderr)
        return EXIT_ERROR
    except (ValueError, KeyError, OSError, MissingDependency) as exc:
        # the project's error classes (EventFileError, BundleError, DatasetError, ...) are
        # ValueErrors; OSError: missing files, directories given as files, full disks
        if debug:
            raise
        print(f"efgcn: error: {error_message(exc)}", file=sys.stderr)
        return EXIT_ERROR
    except Exception as exc:                     # noqa: BLE001 - the last line of defence
        if debug:
            raise
        return _internal_error(exc)


def _internal_error(exc: BaseException) -> int:
    print(f"efgcn: internal error: {type(exc).__name__}: {error_message(exc)} (rerun with "
          f"EFGCN_DEBUG=1 for the traceback)", file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
