"""Write the generated blocks of docs/*.md from the code, so that the tables cannot drift.

A block is everything between ``<!-- generated: NAME -->`` and ``<!-- end: NAME -->``;
NAME is one of :data:`BLOCKS`. ``python tools/docs.py`` rewrites them in place;
``python tools/docs.py --check`` changes nothing and exits 1 naming every block that
differs from what the code says (test/test_docs.py runs it).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mpi08_ros.options import Option, describe_value  # noqa: E402


def _cell(text: str) -> str:
    """Text for a table cell: pipes escaped, and angle brackets, which Markdown would
    take for HTML tags (``<prefix>``)."""
    text = re.sub(r'\s*\(default: [^)]*\)', '', text)  # the table has a default column
    return text.replace('|', '\\|').replace('<', '\\<').replace('>', '\\>').replace('\n', ' ')


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f'{value:g}'


def _default(option: Option) -> str:
    if option.default is None:
        return '(none)'
    if option.kind == 'string':
        return f"`'{option.default}'`"
    return f'`{describe_value(option.default)}`'


def _meaning(option: Option) -> str:
    parts = [option.help]
    if option.choices:
        parts.append('one of ' + ', '.join(f'`{c}`' for c in option.choices))
    if option.minimum is not None and option.kind in ('int', 'double'):
        high = _number(option.maximum) if option.maximum is not None else '…'
        parts.append(f'range {_number(option.minimum)} … {high}')
    if option.dynamic:
        parts.append('**can change while running** (`ros2 param set`)')
    return '; '.join(parts)


def parameter_table(options: Iterable[Option]) -> str:
    """A node's parameters: name, type, default, meaning."""
    lines = ['| parameter | type | default | meaning |', '|---|---|---|---|']
    lines += [f'| `{o.name}` | {o.kind} | {_default(o)} | {_cell(_meaning(o))} |'
              for o in options]
    return '\n'.join(lines) + '\n'


def flag_table(parser: argparse.ArgumentParser) -> str:
    """A command's arguments, from its own argparse parser."""
    lines = ['| argument | default | meaning |', '|---|---|---|']
    for action in parser._actions:  # argparse has no public listing of its actions
        if isinstance(action, argparse._HelpAction):
            continue
        if action.option_strings:
            names = ', '.join(f'`{s}`' for s in action.option_strings)
            if isinstance(action, argparse.BooleanOptionalAction):
                names = f'`{action.option_strings[0]}` / `{action.option_strings[1]}`'
            elif action.nargs != 0:
                metavar = action.metavar or (
                    '{' + ','.join(action.choices) + '}' if action.choices else
                    action.dest.upper())
                if isinstance(metavar, tuple):
                    metavar = ' '.join(metavar)
                if action.nargs == '+':
                    metavar += ' ...'
                names += f' `{metavar}`'
        else:
            names = f'`{action.metavar or action.dest}`'
        default = action.default
        switch = isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction))
        unset = switch or default is None or default is False or \
            default in ('', [], argparse.SUPPRESS)
        shown = '' if unset or not action.option_strings else f'`{describe_value(default)}`'
        lines.append(f'| {names} | {shown} | {_cell(action.help or "")} |')
    return '\n'.join(lines) + '\n'


def topic_table() -> str:
    """The stream's topics, from the catalogue in mpi08_ros/messages/topics.py."""
    from mpi08_ros.messages.topics import CATALOGUE

    lines = ['| topic | type | QoS | what |', '|---|---|---|---|']
    for entry in CATALOGUE:
        lines.append(f'| `{entry.name}` | `{entry.type_name}` | {_cell(entry.qos_text)} | '
                     f'{_cell(entry.what)} |')
    return '\n'.join(lines) + '\n'


def _parser(verb: str) -> argparse.ArgumentParser:
    import importlib

    module = importlib.import_module(f'mpi08_ros.cli.{verb}')
    parser = module.parser()
    parser.prog = f'mpi08 {verb}'
    return parser


def _blocks() -> dict[str, Callable[[], str]]:
    from mpi08_ros import options
    from tools.layers import markdown_table

    return {
        'layers': markdown_table,
        'topics': topic_table,
        'playback-parameters': lambda: parameter_table(options.PLAYBACK_PARAMETERS),
        'visual-hull-parameters': lambda: parameter_table(options.VISUAL_HULL_PARAMETERS),
        'evaluate-parameters': lambda: parameter_table(options.EVALUATE_OPTIONS),
        'evaluate-flags': lambda: flag_table(_parser('evaluate')),
        'convert-flags': lambda: flag_table(_parser('convert')),
        'info-flags': lambda: flag_table(_parser('info')),
        'preview-flags': lambda: flag_table(_parser('preview')),
        'make-demo-take-flags': lambda: flag_table(_parser('make_demo_take')),
    }


#: The names of the generated blocks.
BLOCKS = tuple(_blocks())
_BLOCK = re.compile(r'(<!-- generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- end: '
                    r'(?P=name) -->)', re.S)


def render(text: str, blocks: dict[str, Callable[[], str]] | None = None) -> str:
    """``text`` with every generated block rewritten."""
    blocks = blocks or _blocks()

    def fill(match: re.Match) -> str:
        name = match['name']
        if name not in blocks:
            raise SystemExit(f'unknown generated block {name!r} (known: {", ".join(blocks)})')
        return match.group(1) + blocks[name]() + match.group(4)
    return _BLOCK.sub(fill, text)


def pages() -> list[Path]:
    """The files that may hold generated blocks."""
    return sorted((REPO / 'docs').glob('*.md')) + [REPO / 'README.md']


def main(argv: list[str] | None = None) -> int:
    """Rewrite (or, with --check, compare) every generated block."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--check', action='store_true', help='change nothing; exit 1 if a '
                        'block differs from what the code says')
    args = parser.parse_args(argv)
    blocks = _blocks()
    stale = []
    for page in pages():
        text = page.read_text()
        new = render(text, blocks)
        if new != text:
            stale.append(str(page.relative_to(REPO)) if page.is_relative_to(REPO) else str(page))
            if not args.check:
                page.write_text(new)
    if args.check and stale:
        print(f'generated tables differ from the code in: {", ".join(stale)} (run python '
              f'tools/docs.py)', file=sys.stderr)
        return 1
    if stale and not args.check:
        print(f'rewrote {", ".join(stale)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
