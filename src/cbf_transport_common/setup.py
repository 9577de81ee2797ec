from setuptools import find_packages, setup

package_name = 'cbf_transport_common'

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
    description='Shared pure-Python pieces of cbf_transport: geometry on SO(3) and S^2, system parameters, configuration schema, separations D, message conversions.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [

        ],
    },
)
