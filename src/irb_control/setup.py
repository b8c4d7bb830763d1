"""ament_python packaging for irb_control (built by colcon or pip)."""
import os

from setuptools import find_packages, setup

PACKAGE = 'irb_control'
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
            os.path.join(CONFIG_DIR, 'pd_node.yaml'),
            os.path.join(CONFIG_DIR, 'pbrc_node.yaml'),
            os.path.join(CONFIG_DIR, 'pbrc_node_irb140.yaml'),
            os.path.join(CONFIG_DIR, 'reference_node.yaml'),
        ]),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='IRB dynamics maintainers',
    maintainer_email='maintainers@irb-dynamics.example.com',
    description='Controllers for ABB IRB joints',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'pd_node = irb_control.pd_node:main',
            'pbrc_node = irb_control.pbrc_node:main',
            'reference_node = irb_control.reference_node:main',
            'irb-experiments = irb_control.cli_experiments:main',
        ],
    },
)
