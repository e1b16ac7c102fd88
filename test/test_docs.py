"""Docs that cannot drift: the generated tables equal what the code says, the topic catalogue
they are written from lists exactly the topics a real stream has, and every link between the
pages reaches a file and a heading."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.messages.topics import CATALOGUE
from mpi08_ros.options import StreamOptions

REPO = Path(__file__).resolve().parents[1]


def test_generated_tables_are_what_the_code_says():
    result = subprocess.run([sys.executable, str(REPO / 'tools' / 'docs.py'), '--check'],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_a_stale_table_is_found(tmp_path, monkeypatch):
    sys.path.insert(0, str(REPO))
    from tools import docs

    page = tmp_path / 'page.md'
    page.write_text('<!-- generated: layers -->\nstale table\n<!-- end: layers -->\n')
    monkeypatch.setattr(docs, 'pages', lambda: [page])
    assert docs.main(['--check']) == 1
    assert page.read_text().endswith('stale table\n<!-- end: layers -->\n')  # --check: no change
    assert docs.main([]) == 0 and 'stale table' not in page.read_text()
    assert docs.main(['--check']) == 0


def test_every_topic_of_a_stream_is_in_the_catalogue_with_its_type_and_role(take):
    stream = TakeStream(take, StreamOptions(imu_tf=True), publish_clock=True,
                        compressed_images=True)
    used = set()
    for topic in stream.topics:
        entries = [e for e in CATALOGUE if re.fullmatch(e.pattern, topic.name)]
        assert len(entries) == 1, topic.name
        assert (entries[0].type_name, entries[0].role) == (topic.type_name, topic.role), topic
        used.add(entries[0].name)
    assert used == {e.name for e in CATALOGUE}  # nothing listed that a stream never has


def test_the_docs_show_their_examples_as_the_files_are():
    """An example shown in a page (``<!-- example: PATH -->`` before a code block) is the
    file the tests run, character for character."""
    shown = 0
    for page in sorted((REPO / 'docs').glob('*.md')):
        text = page.read_text()
        for match in re.finditer(r'<!-- example: (\S+) -->\n```\w*\n(.*?)```', text, re.S):
            assert match[2] == (REPO / match[1]).read_text(), (page.name, match[1])
            shown += 1
    assert shown >= 1


def _slug(heading: str) -> str:
    """A heading's anchor as GitHub writes it: lower case, punctuation dropped, spaces to -."""
    return re.sub(r'[^\w\- ]', '', heading.strip().lower()).replace(' ', '-')


def _anchors(page: Path) -> set[str]:
    text = re.sub(r'```.*?```', '', page.read_text(), flags=re.S)  # no headings in code
    return {_slug(match[1]) for match in re.finditer(r'^#{1,6} (.+)$', text, flags=re.M)}


def test_every_link_between_the_pages_reaches_a_file_and_a_heading():
    """A page moved or a heading renamed must not leave a link that leads nowhere."""
    pages = [REPO / 'README.md', REPO / 'CHANGELOG.md', REPO / 'bench' / 'README.md',
             *sorted((REPO / 'docs').glob('*.md'))]
    broken = []
    for page in pages:
        text = re.sub(r'```.*?```', '', page.read_text(), flags=re.S)
        for target in re.findall(r'\]\(([^)\s]+)\)', text):
            if re.match(r'[a-z]+:', target):
                continue  # a web address
            path, _, anchor = target.partition('#')
            linked = (page.parent / path).resolve() if path else page
            if not linked.exists():
                broken.append(f'{page.relative_to(REPO)}: {target} (no such file)')
            elif anchor and linked.suffix == '.md' and anchor not in _anchors(linked):
                broken.append(f'{page.relative_to(REPO)}: {target} (no such heading)')
    assert not broken, '\n'.join(broken)
