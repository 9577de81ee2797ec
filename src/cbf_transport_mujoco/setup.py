from setuptools import find_packages, setup

package_name = 'cbf_transport_mujoco'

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
    maintainer='cbf_transport maintainers',
    maintainer_email='maintainers@cbf-transport.example.org',
    description='A MuJoCo plant node behind the bridge contract (slack cables, contacts).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'mujoco_plant = cbf_transport_mujoco.node:main',
            'mujoco_compare = cbf_transport_mujoco.compare_graph:main',
        ],
    },
)
