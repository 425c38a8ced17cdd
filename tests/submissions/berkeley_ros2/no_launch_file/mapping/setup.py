# Known submission: the package has no launch file; the grader runs it with the course's.
from setuptools import find_packages, setup
import os
from glob import glob

package_name = 'mapping'

setup(
    name=package_name,
    version='0.0.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages',
            ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='student',
    maintainer_email='student@berkeley.edu',
    description='EECS 106A lab 6: occupancy grid mapping',
    license='TODO: License declaration',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'mapping_node = mapping.mapping_node:main',
        ],
    },
)
