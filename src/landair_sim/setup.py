from setuptools import find_packages, setup

package_name = 'landair_sim'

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
        'Coupled-dynamics plant of the landair deformable land-air robot, MCAP recording '
        'and replay, and visualization markers.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = landair_sim.plant_node:main',
            'record = landair_sim.record_node:main',
            'replay = landair_sim.replay_node:main',
            'recover = landair_sim.recover:main',
            'viz = landair_sim.viz_node:main',
        ],
    },
)
