from setuptools import find_packages, setup

package_name = 'cbf_transport_control'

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
    description='Controllers: payload controller, force allocation, UAV cable controller, conic CBF QP (pure Python) and their nodes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'allocator_node = cbf_transport_control.allocator_node:main',
            'uav_node = cbf_transport_control.uav_node:main',
        ],
    },
)
