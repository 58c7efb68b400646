from setuptools import find_packages, setup

package_name = 'landair_model'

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
        'The landair robot model shared by the simulator and the controllers: validated '
        'parameters, arm geometry and inertia, the ground-effect and tire laws, terrain, the '
        'command types and the mode enum. Pure Python, no rclpy.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
