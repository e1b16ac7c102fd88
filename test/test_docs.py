"""Docs that cannot drift: the generated tables equal what the code says, and the topic
catalogue they are written from lists exactly the topics a real stream has."""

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
