"""ament_python package teleop_channel."""

from setuptools import find_packages, setup

package_name = 'teleop_channel'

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
    description='The delay channel between master and slave.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'channel = teleop_channel.channel_node:main',
        ],
    },
)
