import os
import sys
from glob import glob

from setuptools import Extension, find_packages, setup

package_name = 'mpi08_ros'
#: The version, written here only: the package reads it from the installed metadata and a
#: test checks that package.xml agrees.
version = '0.1.0'
#: The verbs of ``mpi08`` (mpi08_ros/cli/main.py).
VERBS = ('playback', 'convert', 'info', 'make_demo_take', 'preview', 'visual_hull', 'evaluate')


def console_scripts() -> list[str]:
    """``mpi08`` always; one executable per verb only in a ROS workspace.

    ``ros2 run mpi08_ros <verb>`` looks for executables in ``lib/mpi08_ros/``, where colcon
    installs them (it runs ``setup.py install`` or ``develop``; setup.cfg names the
    directory). A pip install (a wheel, PEP 517) puts scripts on the virtualenv's PATH,
    where bare ``convert`` and ``info`` would hide ImageMagick's and GNU's: there it gets
    ``mpi08`` alone, whose verbs are the same names (as rosbags ships ``rosbags-convert``).
    """
    scripts = ['mpi08 = mpi08_ros.cli.main:main']
    if {'install', 'develop'} & set(sys.argv[1:]):
        scripts += [f'{verb} = mpi08_ros.cli.main:{verb}' for verb in VERBS]
    return scripts


setup(
    name=package_name,
    version=version,
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'bench.*']),
    package_data={package_name: ['py.typed', 'dataset/_rlefill.pyi', 'ros/*.xml',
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
    entry_points={'console_scripts': console_scripts()},
)
