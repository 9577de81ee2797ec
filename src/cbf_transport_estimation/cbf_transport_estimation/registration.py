"""What this package declares to the rest of the project (``cbf_transport_common.registry``): the
config section ``estimator`` of the estimator node (started by the launcher when
``sensors.enabled``)."""

from cbf_transport_common.registry import ConfigSection

SECTION = ConfigSection('estimator', 'cbf_transport_estimation.params:EstimatorParams.from_section',
                        nodes=('estimator',), what="the estimator's filters: noises, k-sigma bounds, horizon")
