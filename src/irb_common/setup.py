"""ament_python packaging for irb_common (built by colcon or pip)."""
import os

from setuptools import find_packages, setup

PACKAGE = 'irb_common'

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
    description='ROS 2 plumbing shared by the IRB nodes',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'irb_compose = irb_common.compose:main',
            'irb_trigger = irb_common.trigger:main',
        ],
    },
)
