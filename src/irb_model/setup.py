"""ament_python packaging for irb_model (built by colcon or pip)."""
import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'irb_model'
# The workspace-level config/ folder holds the YAML parameter files; they are installed to share/PACKAGE/config.
CONFIG_DIR = os.path.join('..', '..', 'config')

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [os.path.join('resource', PACKAGE)]),
        (os.path.join('share', PACKAGE), ['package.xml']),
        (os.path.join('share', PACKAGE, 'config'), [
            os.path.join(CONFIG_DIR, 'irb140_joint6_table3_2.yaml'),
        ]),
        # The robot descriptions (irb_model.robots): one YAML per robot.
        (os.path.join('share', PACKAGE, 'config', 'robots'),
         sorted(glob.glob(os.path.join(CONFIG_DIR, 'robots', '*.yaml')))),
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
