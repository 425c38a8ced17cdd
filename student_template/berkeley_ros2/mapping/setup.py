from glob import glob

from setuptools import find_packages, setup

package_name = 'mapping'

setup(
    name=package_name,
    version='0.0.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='EECS C106A course staff',
    maintainer_email='ee106a@berkeley.edu',
    description='Building occupancy grids with a TurtleBot',
    license='BSD',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'mapping_node = mapping.mapping_node:main',
        ],
    },
)
