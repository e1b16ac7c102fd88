"""The Fast DDS profile a node that publishes 1 MB images needs.

It is applied unless the user configured DDS.

Fast DDS's default shared-memory segment (512 KB) cannot hold one 1004 x 1004 mask, so
large messages would fall back to UDP fragments on the same host. Our profile
(``fastdds_large_data.xml`` beside this module) gives the node's participant a 32 MB
segment; subscribers need nothing.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

_DDS_SETTINGS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE',
                 'FASTDDS_BUILTIN_TRANSPORTS')


def configure_fastdds(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Use our large-shared-memory Fast DDS profile unless the user configured DDS.

    Returns the profile path when it was applied. Must run before rclpy.init.
    """
    if environ.get('MPI08_ROS_FASTDDS_PROFILE', '1').lower() in ('0', 'false', 'no', 'off'):
        return None
    if environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp':
        return None
    if any(environ.get(name) for name in _DDS_SETTINGS):
        return None
    profile = Path(__file__).resolve().with_name('fastdds_large_data.xml')
    environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    return str(profile)
