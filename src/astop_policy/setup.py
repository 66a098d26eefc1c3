"""Install the astop_policy ament_python package."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'astop_policy'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/graphs', glob('graphs/*.yaml')),
        # The shipped policies live at the repository's top level; policies/ here is a
        # relative link to them, so the data files stay inside the package (and colcon's
        # build directory mirrors them inside build/).
        *[('share/' + package_name + '/policies/' + graph,
           sorted(glob(os.path.join('policies', graph, '*.json'))))
          for graph in ('fig3', 'fig5')],
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='The ASTOP ROS 2 project',
    maintainer_email='astop-ros2@users.noreply.github.com',
    description='ASTOP, OP and SP learners, policy files, cross-play, and the drone node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'astop = astop_policy.cli:main',
            'drone = astop_policy.drone_node:main',
        ],
    },
)
