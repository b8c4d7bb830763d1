"""ament_python packaging for irb_model (built by colcon or pip)."""
import os

from setuptools import find_packages, setup

PACKAGE = 'irb_model'
# Everything under this package's config/ is installed to share/PACKAGE/config/, sub-folders kept.
CONFIG_FILES = [(os.path.join('share', PACKAGE, folder), sorted(os.path.join(folder, name) for name in names))
                for folder, _, names in sorted(os.walk('config')) if names]

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [os.path.join('resource', PACKAGE)]),
        (os.path.join('share', PACKAGE), ['package.xml']),
        *CONFIG_FILES,
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='IRB dynamics maintainers',
    maintainer_email='maintainers@irb-dynamics.example.com',
    description='ROS-free dynamics of ABB IRB robots',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'irb-robot = irb_model.cli_robot:main',
        ],
    },
)
