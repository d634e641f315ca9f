"""ament_python package teleop_bringup."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'teleop_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/config/sros2', glob('config/sros2/*.policy.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='teleop maintainers',
    maintainer_email='teleop@example.org',
    description='Bringup of the bilateral teleoperator.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'teleop-launch = teleop_bringup.launcher:main',
        ],
    },
)
