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
    description='A MuJoCo plant with the interface of cbf_transport_sim Plant (slack cables, contacts).',
    license='Apache-2.0',
)
