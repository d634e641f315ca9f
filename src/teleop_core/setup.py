"""ament_python package teleop_core."""

from setuptools import find_packages, setup

package_name = 'teleop_core'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='teleop maintainers',
    maintainer_email='teleop@example.org',
    description='Pure core of the bilateral teleoperator (no rclpy).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'teleop-sim = teleop_core.cli.sim:main',
            'teleop-report = teleop_core.cli.report:main',
        ],
    },
)
