"""Install uam_control; executables go to lib/uam_control so that `ros2 run uam_control EXE` finds them."""
from setuptools import find_packages, setup

package_name = 'uam_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='uam developers',
    maintainer_email='dev@uam.example.org',
    description='Control laws (PFL, iterative steering, DFL, computed torque), models, estimation and fault detection (no rclpy), and the controller and supervisor nodes. Runs without the simulator or MuJoCo.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = uam_control.controller.controller_node:main',
            'control_loop = uam_experiments.control_loop:main',
            'supervisor_node = uam_control.supervisor.supervisor_node:main',
            'recorder_node = uam_experiments.recorder_node:main',
            'experiment = uam_experiments.experiment:main',
            'analyze_robot = uam_control.analysis.analyze_robot:main',
        ],
    },
)
