"""The rooms of the package and which may import which: the one table, checked by
test/test_layers.py and written into docs/architecture.md by tools/docs.py.

A room is a subpackage (or, for the foundation, a few modules at the package root). A
module may import its own room and the rooms listed for it, nothing else of the package;
imports inside functions count too. Lower rooms never import higher ones.
"""

from __future__ import annotations

#: room -> (what it holds, the rooms it may import, may it import ROS packages).
ROOMS: dict[str, tuple[str, tuple[str, ...], bool]] = {
    'foundation': ('errors.py (the one error family), options.py (every option once), '
                   'outputs.py (checked, atomic output files), signals.py (the stop flag)',
                   (), False),
    'geometry': ('numpy only: projection, voxel visual hull, silhouette consistency, the RLE '
                 'order decision -- arrays in, arrays out', ('foundation',), False),
    'dataset': ('the readers of the database\'s files, Take and open_take, listings, and the '
                'geometry of a whole take', ('foundation', 'geometry'), False),
    'demo': ('the synthetic demo take, its format writers and its cache',
             ('foundation', 'geometry', 'dataset'), False),
    'scoring': ('scores of a tracker against a take: inertial angles, offsets, failure '
                'runs, silhouette IoU, the report and its plot', ('foundation', 'geometry',
                                                                  'dataset'), False),
    'preview': ('the preview PNG (matplotlib\'s Agg canvas)',
                ('foundation', 'geometry', 'dataset'), False),
    'messages': ('dataset <-> ROS messages, no node: names, topics and QoS roles, the stamp '
                 'rule, builders, readers, CDR, the take as a stream of serialised messages',
                 ('foundation', 'geometry', 'dataset'), True),
    'recording': ('the MCAP writer, schemas, the recorder, convert and convert --all',
                  ('foundation', 'dataset', 'messages'), True),
    'ros': ('the ROS glue every node shares: parameters, QoS profiles, the Fast DDS profile, '
            'rclpy start-up, a serialised publisher, exact-time sync',
            ('foundation', 'messages'), True),
    'nodes': ('one subpackage per node (playback, visual_hull); a node never imports another',
              ('foundation', 'geometry', 'dataset', 'demo', 'scoring', 'messages', 'recording',
               'ros'), True),
    'cli': ('thin commands: mpi08 <verb> (main.py), one module per verb, _common for their '
            'flags and one error boundary; a verb never imports another',
            ('foundation', 'geometry', 'dataset', 'demo', 'scoring', 'preview', 'messages',
             'recording', 'ros', 'nodes'), True),
}

#: Modules at the package root that form the foundation (they import only each other).
FOUNDATION_MODULES = ('errors', 'options', 'outputs', 'signals')

#: The public facade ``mpi08_ros/__init__.py`` may load these lazily (PEP 562).
FACADE_IMPORTS = ('foundation', 'dataset')


def room_of(module: str) -> str:
    """The room of a module ``mpi08_ros.<...>`` (``api`` for the facade itself)."""
    parts = module.split('.')
    assert parts[0] == 'mpi08_ros', module
    if len(parts) == 1:
        return 'api'
    if parts[1] in FOUNDATION_MODULES:
        return 'foundation'
    if parts[1] == '__main__':
        return 'cli'
    return parts[1]


def subroom_of(module: str) -> str | None:
    """``nodes.playback`` or ``cli.convert``: the part of a room that may not import its
    siblings (None for rooms without that rule)."""
    parts = module.split('.')
    if len(parts) >= 3 and parts[1] in ('nodes', 'cli'):
        return '.'.join(parts[1:3])
    return None


def markdown_table() -> str:
    """The table as docs/architecture.md shows it."""
    lines = ['| room | holds | may import | ROS |', '|---|---|---|---|']
    for room, (holds, allowed, ros) in ROOMS.items():
        path = 'package root' if room == 'foundation' else f'`mpi08_ros/{room}/`'
        lines.append(f'| **{room}** ({path}) | {holds} | '
                     f'{", ".join(allowed) if allowed else "nothing"} | '
                     f'{"yes" if ros else "no"} |')
    return '\n'.join(lines) + '\n'
