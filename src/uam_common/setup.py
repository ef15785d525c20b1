"""Install uam_common: robot descriptions (share/uam_common/robots), parameter specs, helpers."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'uam_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The robot files live at the repository root (config/robots, the public layout);
        # installed here so that every package finds them through the ament index.
        ('share/' + package_name + '/robots', sorted(glob('../../config/robots/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='uam developers',
    maintainer_email='dev@uam.example.org',
    description='Robot descriptions and their validator, parameter specs, realtime helpers; '
                'ROS-only helpers in uam_common.ros. Imports neither MuJoCo nor the simulator.',
    license='Apache-2.0',
)
