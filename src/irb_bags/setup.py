"""ament_python packaging for irb_bags (built by colcon or pip)."""
import os

from setuptools import find_packages, setup

PACKAGE = 'irb_bags'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [os.path.join('resource', PACKAGE)]),
        (os.path.join('share', PACKAGE), ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='IRB dynamics maintainers',
    maintainer_email='maintainers@irb-dynamics.example.com',
    description='Crash-safe recording, reading, checking and recovery of ROS 2 bags of robot runs (ROS-free but '
                'for recorder_node), CSV import and torque-log merging',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'irb-bag = irb_bags.cli:main',
            'recorder_node = irb_bags.recorder_node:main',
        ],
    },
)
