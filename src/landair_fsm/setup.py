from setuptools import find_packages, setup

package_name = 'landair_fsm'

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
        'Mode state machine and servo unlock-fold-lock sequencing of the landair land-air'
        ' robot.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fsm = landair_fsm.fsm_node:main',
        ],
    },
)
