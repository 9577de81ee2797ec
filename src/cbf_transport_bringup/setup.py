from setuptools import find_packages, setup

package_name = 'cbf_transport_bringup'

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
    description='Launcher, recorder, analysis, in-process reference run and benchmarks of cbf_transport.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cbf_launch = cbf_transport_bringup.launcher:main',
            'cbf_paper = cbf_transport_bringup.paper:main',
            'cbf_results = cbf_transport_bringup.paper:matrix_main',
            'cbf_analyze = cbf_transport_bringup.analysis:main',
            'cbf_animate = cbf_transport_bringup.animate:main',
            'cbf_markers = cbf_transport_bringup.marker_bag:main',
            'cbf_reference = cbf_transport_bringup.reference_run:main',
            'cbf_collision_study = cbf_transport_bringup.collision_study:main',
            'cbf_smoke = cbf_transport_bringup.smoke:main',
            'cbf_bench = cbf_transport_bringup.bench:main',
            'cbf_sweep = cbf_transport_bringup.sweep:main',
            'cbf_viz_bench = cbf_transport_bringup.viz_bench:main',
            'cbf_send_path = cbf_transport_bringup.path_client:main',
            'recorder_node = cbf_transport_bringup.recorder_node:main',
            'visualizer_node = cbf_transport_bringup.visualizer_node:main',
        ],
    },
)
