from setuptools import find_packages, setup

package_name = 'landair_common'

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
        'Common ROS plumbing of the landair nodes: topic names, QoS by role, the lockstep step '
        'bookkeeping, the node entry point, StackNode, declared parameters, message builders '
        'and time helpers, process and test helpers.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
