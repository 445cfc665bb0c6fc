"""Packaging of quad_attitude_ctrl: an ament_python package, built by colcon or installed by pip."""

from setuptools import find_packages, setup

package_name = 'quad_attitude_ctrl'

setup(
    name=package_name,
    version='0.1.0',  # keep equal to package.xml (tests/test_packaging.py checks)
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        # The ament index marker and the manifest make the package findable by ament_index_python.
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    zip_safe=True,
    # The loop's laws are plugins like any other (quad_common.law_plugins): controller:=NAME picks one.
    entry_points={'console_scripts': [
        'attitude_node = quad_attitude_ctrl.attitude_node:main',
    ], 'quad.laws.attitude': [
        'nftsmc = quad_attitude_ctrl.nftsmc:LAW',
        'abftsmc = quad_attitude_ctrl.baselines:ABFTSMC',
        'bsmc = quad_attitude_ctrl.baselines:BSMC',
        'pid = quad_attitude_ctrl.baselines:PID',
    ]},
)
