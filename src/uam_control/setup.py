"""Install uam_control; executables go to lib/uam_control so that `ros2 run uam_control EXE` finds them."""
import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'uam_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'launch'), glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='uam developers',
    maintainer_email='dev@uam.example.org',
    description='Control core (PFL, iterative steering, DFL, fault detection; no rclpy) and the controller, supervisor and recorder nodes and experiment runner.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = uam_control.controller_node:main',
            'control_loop = uam_control.control_loop:main',
            'supervisor_node = uam_control.supervisor_node:main',
            'recorder_node = uam_control.recorder_node:main',
            'experiment = uam_control.experiment:main',
        ],
    },
)
