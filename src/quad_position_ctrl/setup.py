"""Packaging of quad_position_ctrl: an ament_python package, built by colcon or installed by pip."""

from setuptools import find_packages, setup

package_name = 'quad_position_ctrl'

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
        'position_node = quad_position_ctrl.position_node:main',
    ], 'quad.laws.position': [
        'rbfnnbc = quad_position_ctrl.rbfnnbc:LAW',
        'ab = quad_position_ctrl.baselines:AB',
        'ismc = quad_position_ctrl.baselines:ISMC',
        'pid = quad_position_ctrl.baselines:PID',
    ]},
)
