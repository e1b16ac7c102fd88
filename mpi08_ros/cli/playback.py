"""``playback``: not implemented yet (see the project's issues)."""

from __future__ import annotations

import argparse
import sys

from ._common import EXIT_ERROR, print_error, run_main


def parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    return argparse.ArgumentParser(prog='playback', description='playback an MPI08 take '
                                   '(not implemented yet).')


def run(args: argparse.Namespace) -> int:
    """Say that the command does not exist yet."""
    print_error('playback is not implemented yet')
    return EXIT_ERROR


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    sys.exit(run_main(parser(), run, argv))
