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

from mpi08_ros import signals
from mpi08_ros.dataset import DatasetWarning
from mpi08_ros.errors import Interrupted, Mpi08Error, OptionError
from mpi08_ros.options import OPTIONS, Option, StreamOptions, TakeOptions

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
    signals.install()  # a no-op after mpi08_ros.cli.main; not when called from Python
    args = parser.parse_args(argv)
    try:
        signals.checkpoint()  # a signal during the start-up imports
        return run(args)
    except Mpi08Error as exc:
        print_error(describe_error(exc))
        return EXIT_ERROR
    except Interrupted:
        print_error('interrupted')
        return signals.exit_code()
    except KeyboardInterrupt:  # main() called from Python, without our handlers
        print_error('interrupted')
        return EXIT_INTERRUPTED


class _Flatten(argparse.Action):
    """Joins the values of an array flag, each already split at its commas."""

    def __init__(self, *args: Any, nonempty: bool = False, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.nonempty = nonempty

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        items = [item for value in values for item in value]
        if self.nonempty and not items:
            parser.error(f'argument {option_string}: name at least one value')
        setattr(namespace, self.dest, items)


def view_number(text: str) -> int:
    """One view number for argparse (ArgumentTypeError -> exit 2)."""
    try:
        view = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected view numbers like 0 1 3 or 0,1,3, got '
                                         f'{text!r}') from None
    if view < 0:
        raise argparse.ArgumentTypeError('view numbers are not negative')
    return view


def add_array(parser: argparse.ArgumentParser, flag: str, *, metavar: str,
              element: Callable[[str], Any] = str, nonempty: bool = False,
              keep_empty: bool = False, **kwargs: Any) -> None:
    """Add an array flag taking ``--flag A B C``, ``--flag A,B,C`` or a mix alike.

    Each value is converted by ``element`` (an argparse type: ArgumentTypeError -> exit 2).
    With ``keep_empty``, an empty value (``''`` or ``A,,C``) is an entry of its own.
    """
    def split(text: str) -> list[Any]:
        parts = [part.strip() for part in text.split(',')]
        return [element(part) for part in parts if part or keep_empty]
    split.__name__ = getattr(element, '__name__', 'value')  # argparse names it in errors

    parser.add_argument(flag, nargs='+', type=split, action=_Flatten, metavar=metavar,
                        nonempty=nonempty, **kwargs)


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
    elif option.kind in ('int_array', 'string_array'):
        kwargs.update(overrides)
        help_text = kwargs.pop('help') + ' (several: A B C or A,B,C)'
        add_array(parser, option.flag, metavar=option.metavar or 'VALUE',
                  element=view_number if option.kind == 'int_array' else str,
                  keep_empty=option.per_sensor, help=help_text, **kwargs)
        return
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
    from mpi08_ros.options import TAKE_OPTIONS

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
    from mpi08_ros.dataset import open_take

    return open_take(args.take_dir, take_options(args), **changes)
