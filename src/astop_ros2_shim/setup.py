"""Install the astop_ros2_shim ament_python package."""

from setuptools import find_packages, setup

package_name = 'astop_ros2_shim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='The ASTOP ROS 2 project',
    maintainer_email='astop-ros2@users.noreply.github.com',
    description='A small ros2 command for the PyPI-wheel setup, which has no ros2cli.',
    license='Apache-2.0',
)
