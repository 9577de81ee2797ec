"""What this package declares to the rest of the project (``cbf_transport_common.registry``): the
config section ``visualizer`` of the visualiser node."""

from cbf_transport_common.registry import ConfigSection

SECTION = ConfigSection('visualizer', 'cbf_transport_viz.live_scene:VisualizerParams.from_section',
                        nodes=('visualizer',), what='the live 3D view: rates, colours, what it draws')
