"""What every command shares: the one error boundary, exit codes, option flags.

Exit codes: 0 success, 1 invalid take, refused option or failed output (one plain
line on stderr, no traceback), 2 usage (argparse), 130 interrupted by SIGINT (Ctrl-C),
143 by SIGTERM (``timeout``, SLURM's ``scancel``, systemd), with nothing left of the
output. Only
:class:`~mpi08_ros.errors.Mpi08Error` becomes a one-line error: any other exception
is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from ..dataset import DatasetWarning
from ..errors import Interrupted, Mpi08Error, OptionError
from ..options import OPTIONS, Option, StreamOptions, TakeOptions
from . import startup

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


def print_error(message: object) -> None:
    """``error: <message>`` on stderr."""
    print(f'error: {message}', file=sys.stderr, flush=True)


def print_warnings(warnings: Iterable[DatasetWarning]) -> None:
    """``warning: <message>`` on stderr, one line each."""
    for warning in warnings:
        print(f'warning: {warning}', file=sys.stderr)


def describe_error(exc: Mpi08Error) -> str:
    """The one line a command prints for an error; options are named by their flag."""
    if isinstance(exc, OptionError):
        option = OPTIONS.get(exc.name)
        name = option.flag if option is not None else exc.name
        return f'{name}: {exc.problem}'
    return str(exc)


def run_main(parser: argparse.ArgumentParser, run: Callable[[argparse.Namespace], int],
             argv: Sequence[str] | None = None) -> int:
    """Parse (usage errors exit 2), run, and turn our errors into one line and exit 1."""
    args = parser.parse_args(argv)
    try:
        startup.checkpoint()  # a signal during the start-up imports
        return run(args)
    except Mpi08Error as exc:
        print_error(describe_error(exc))
        return EXIT_ERROR
    except Interrupted:
        print_error('interrupted')
        return startup.exit_code()
    except KeyboardInterrupt:  # main() called from Python, without our handlers
        print_error('interrupted')
        return EXIT_INTERRUPTED


def views_argument(text: str) -> list[int]:
    """``0,1,3`` -> [0, 1, 3] for argparse (ArgumentTypeError -> exit 2)."""
    try:
        views = [int(part) for part in text.split(',') if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected view numbers like 0,1,3, got {text!r}') \
            from None
    if any(view < 0 for view in views):
        raise argparse.ArgumentTypeError('view numbers are not negative')
    return views


def _checked(option: Option, convert: Callable[[str], Any]) -> Callable[[str], Any]:
    """An argparse type that converts and then applies the option's own check."""
    def parse(text: str) -> Any:
        value = convert(text)
        try:
            return option.check(value)
        except OptionError as exc:
            raise argparse.ArgumentTypeError(exc.problem) from None
    parse.__name__ = option.kind  # argparse names the type in its messages
    return parse


def add_option(parser: argparse.ArgumentParser, option: Option, **overrides: Any) -> None:
    """The flag of one option: type, choices, default and help from the option."""
    kwargs: dict[str, Any] = {'dest': option.name, 'help': option.help,
                              'default': option.default}
    if option.kind == 'bool':
        kwargs['action'] = argparse.BooleanOptionalAction
    elif option.choices:
        kwargs['choices'] = option.choices
    elif option.kind == 'int_array':
        kwargs['type'] = views_argument
        kwargs['metavar'] = 'N,N,...'
    elif option.kind == 'string_array':
        kwargs['nargs'] = '+'
        kwargs['metavar'] = 'FILE'
    elif option.kind == 'int':
        kwargs['type'] = _checked(option, int)
    elif option.kind == 'double':
        kwargs['type'] = _checked(option, float)
    if option.kind != 'bool' and option.default not in ('', []):
        kwargs['help'] += f' (default: {option.default})'
    kwargs.update(overrides)
    parser.add_argument(option.flag, **kwargs)


def add_options(parser: argparse.ArgumentParser, options: Iterable[Option]) -> None:
    """The flags of several options."""
    for option in options:
        add_option(parser, option)


def add_take_arguments(parser: argparse.ArgumentParser) -> None:
    """The take directory and the options that find and read a take."""
    from ..options import TAKE_OPTIONS

    parser.add_argument('take_dir', help='take directory or MPI08 database root')
    add_options(parser, TAKE_OPTIONS)


def take_options(args: argparse.Namespace) -> TakeOptions:
    """The TakeOptions the shared flags give."""
    return TakeOptions.from_values(vars(args))


def stream_options(args: argparse.Namespace) -> StreamOptions:
    """The StreamOptions the shared flags give."""
    return StreamOptions.from_values(vars(args))


def open_take_from_args(args: argparse.Namespace, **changes: Any):
    """open_take with the shared flags (and any changes)."""
    from ..dataset import open_take

    return open_take(args.take_dir, take_options(args), **changes)
