"""Packaging of quad_studies: an ament_python package, built by colcon or installed by pip."""

from setuptools import find_packages, setup

package_name = 'quad_studies'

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
    # Library only: no console scripts.
)
