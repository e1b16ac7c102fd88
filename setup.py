import os
from glob import glob

from setuptools import Extension, find_packages, setup

package_name = 'mpi08_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'bench.*']),
    package_data={package_name: ['py.typed', 'dataset/_rlefill.pyi', 'playback/*.xml',
                                 'recording/vendored/share/*/msg/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The ready-made views and the launch file (per extension: a directory in the list
        # would break data_files).
        (os.path.join('share', package_name, 'config'),
         sorted(glob('config/*.yaml') + glob('config/*.rviz') + glob('config/*.json'))),
        (os.path.join('share', package_name, 'launch'), sorted(glob('launch/*.launch.py'))),
    ],
    # Our C silhouette decoder, 3x faster than numpy's path (make bench); optional: where it
    # cannot be built (no compiler), numpy decodes the same pixels.
    ext_modules=[Extension('mpi08_ros.dataset._rlefill', ['mpi08_ros/dataset/_rlefill.c'],
                           extra_compile_args=['-O3'], optional=True)],
    install_requires=['setuptools'],
    python_requires='>=3.11',
    zip_safe=False,
    maintainer='mpi08_ros maintainers',
    maintainer_email='maintainers@mpi08-ros.org',
    description='The MPI08 human-motion database as live ROS 2 topics and MCAP recordings.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'playback = mpi08_ros.cli.main:playback',
            'convert = mpi08_ros.cli.main:convert',
            'info = mpi08_ros.cli.main:info',
            'make_demo_take = mpi08_ros.cli.main:make_demo_take',
            'preview = mpi08_ros.cli.main:preview',
            'visual_hull = mpi08_ros.cli.main:visual_hull',
        ],
    },
)
