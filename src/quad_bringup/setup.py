"""Packaging of quad_bringup: an ament_python package, built by colcon or installed by pip."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'quad_bringup'

setup(
    name=package_name,
    version='0.1.0',  # keep equal to package.xml (tests/test_packaging.py checks)
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        # The ament index marker and the manifest make the package findable by ament_index_python.
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # Every file of config/ (parameter YAML, the Fast DDS profile, ...) and the scenario YAML files,
        # for lookup through the share dir. Both land in share/quad_bringup/config;
        # tests/test_packaging.py checks that their file names don't collide.
        ('share/' + package_name + '/config',
         sorted(f for f in glob('config/*') + glob('scenarios/*.yaml') if os.path.isfile(f))),
        # The shipped scenario distributions and the distribution-tuned gain files (quad compare
        # --distribution reads tuned/ through data_files.package_data_dir).
        ('share/' + package_name + '/distributions', sorted(glob('distributions/*.yaml'))),
        ('share/' + package_name + '/tuned', sorted(f for f in glob('tuned/*') if os.path.isfile(f))),
    ],
    zip_safe=True,
    # No console scripts: its processes run as `python -m quad_bringup.container` (the quad CLI is
    # quad_cli's, the recorder node quad_recording's).
)
