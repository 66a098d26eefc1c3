"""Install the astop_sim ament_python package."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'astop_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')
         + glob('config/*.rviz') + glob('config/*.json')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools', 'numpy', 'pybullet', 'foxglove-sdk'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='The ASTOP ROS 2 project',
    maintainer_email='astop-ros2@users.noreply.github.com',
    description='PyBullet Crazyflie world, referee, cross-play runner and bag tools.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'world = astop_sim.world.node:main',
            'referee = astop_sim.referee.node:main',
            'crossplay = astop_sim.trials.crossplay:main',
            'bench = astop_sim.bench.cli:main',
            'recorder = astop_sim.bag.recorder:main',
            'replay = astop_sim.bag.replay:main',
            'bag = astop_sim.bag.cli:main',
            'viz = astop_sim.viz.node:main',
        ],
    },
)
