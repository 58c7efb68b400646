from setuptools import find_packages, setup

package_name = 'landair_bringup'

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
        'Launch-free orchestration of the landair stack: scenarios, the mission client, the '
        'run and experiments entry points, the pure-core loop, bag metrics and reports.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'run = landair_bringup.run:main',
            'experiments = landair_bringup.experiments:main',
        ],
    },
)
