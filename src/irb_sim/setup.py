"""ament_python packaging for irb_sim (built by colcon or pip)."""
import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'irb_sim'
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
            os.path.join(CONFIG_DIR, 'sim_node.yaml'),
            *sorted(glob.glob(os.path.join(CONFIG_DIR, 'sim_node_*.yaml'))),  # one per robot
        ]),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='IRB dynamics maintainers',
    maintainer_email='maintainers@irb-dynamics.example.com',
    description='Simulated ABB IRB robots (joint 6 of the IRB 140, or the whole arm)',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'sim_node = irb_sim.sim_node:main',
        ],
    },
)
