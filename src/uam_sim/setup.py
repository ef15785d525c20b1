"""Install uam_sim; executables go to lib/uam_sim so that `ros2 run uam_sim EXE` finds them."""
from setuptools import find_packages, setup

package_name = 'uam_sim'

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
    description='MuJoCo simulator of passive-joint robots: engine (no rclpy) and sim_node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = uam_sim.sim_node:main',
        ],
    },
)
