from setuptools import find_packages, setup

package_name = 'landair_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='landair maintainers',
    maintainer_email='maintainers@landair.dev',
    description=(
        'JLT trajectory planner (ruckig), LQR auxiliary controller (python-control) and '
        'cascade PID baseline of the landair land-air robot.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'planner = landair_control.planner_node:main',
            'controller = landair_control.controller_node:main',
        ],
    },
)
