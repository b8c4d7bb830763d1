"""ament_python packaging for irb_driver (built by colcon or pip)."""
import os

from setuptools import find_packages, setup

PACKAGE = 'irb_driver'
# Everything under this package's config/ is installed to share/PACKAGE/config/, sub-folders kept.
CONFIG_FILES = [(os.path.join('share', PACKAGE, folder), sorted(os.path.join(folder, name) for name in names))
                for folder, _, names in sorted(os.walk('config')) if names]

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['proto/egm.proto', 'proto/LICENSE']},
    data_files=[
        ('share/ament_index/resource_index/packages', [os.path.join('resource', PACKAGE)]),
        (os.path.join('share', PACKAGE), ['package.xml']),
        *CONFIG_FILES,
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='IRB dynamics maintainers',
    maintainer_email='maintainers@irb-dynamics.example.com',
    description='ABB robot controllers over EGM (Externally Guided Motion): driver node and a fake controller',
    license='Apache-2.0 (the vendored egm.proto and its generated code: BSD-3-Clause, ABB)',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'egm_driver_node = irb_driver.egm_driver_node:main',
            'irb-fake-egm = irb_driver.fake_controller:main',
        ],
    },
)
