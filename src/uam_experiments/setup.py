"""Install uam_experiments; executables go to lib/uam_experiments (`ros2 run uam_experiments EXE`)."""
import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'uam_experiments'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'launch'), glob('launch/*.launch.py')),
        (os.path.join('share', package_name, 'experiments'),
         sorted(glob('../../config/experiments/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='uam developers',
    maintainer_email='dev@uam.example.org',
    description='Experiment tooling that composes the simulator and the controllers: runner, '
                'offline runner, control_loop, recorder_node, bags, analysis, figures, launch.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'control_loop = uam_experiments.control_loop:main',
            'recorder_node = uam_experiments.recorder_node:main',
            'experiment = uam_experiments.experiment:main',
            'sweep = uam_experiments.sweeps.sweep_command:main',
        ],
    },
)
