"""The ``estimator`` section of a config file: the noises the filters assume, the error bounds'
``k_sigma``, the predictor's step and the horizon after which an estimate is stale.

Process noise (``kalman.py``): per body a white acceleration of density ``*_accel_noise`` and a
slowly varying acceleration bias, a random walk of density ``*_accel_bias_noise``; they stand for
what the model does not know (the disturbances, the actuators' lag, model errors). The defaults
match the sensor defaults (``sensors.py``: 1 mm, 0.5 deg) and the disturbances of section 5.1
(0.3-0.5 N on 1 kg UAVs, 0.5 N on the payload, 0.4 N m on it; changing at about 2 rad/s); see
``tests/estimation/test_estimator.py`` for the consistency they give.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cbf_transport_common.schema import Schema, spec, validate
from cbf_transport_common.validation import Section

_POS = {'lo': 0.0, 'lo_open': True}


@dataclass(frozen=True)
class EstimatorParams(Schema):
    """The ``estimator`` section.

    Attributes:
        payload_accel_noise: density of the payload's white unmodelled acceleration [m/s^2/sqrt(Hz)].
        payload_accel_bias_noise: density of the random walk of its acceleration bias
            [m/s^3/sqrt(Hz)].
        payload_angular_accel_noise: likewise for its angular acceleration [rad/s^2/sqrt(Hz); body].
        payload_angular_accel_bias_noise: and its angular acceleration bias [rad/s^3/sqrt(Hz)].
        uav_accel_noise: each UAV's white unmodelled acceleration [m/s^2/sqrt(Hz)].
        uav_accel_bias_noise: the random walk of each UAV's acceleration bias [m/s^3/sqrt(Hz)].
        position_noise: standard deviation of a measured position per axis [m].
        attitude_noise: standard deviation of a measured attitude per axis [rad].
        initial_velocity: standard deviation of the velocities at the first frame [m/s]
            (they start at 0).
        initial_angular_velocity: likewise for the payload's angular velocity [rad/s].
        initial_accel_bias: standard deviation of the acceleration biases at the first frame
            [m/s^2] (they start at 0).
        initial_angular_accel_bias: likewise for the payload's angular acceleration bias [rad/s^2].
        k_sigma: the error bounds are ``k_sigma sqrt(largest eigenvalue)`` of a covariance.
        step: longest RK4 step of the model predictor [s].
        actuator_lag: the time constant of the first-order lag with which the estimator's model
            applies the commands (the vehicles' motors; ``actuators.lag`` of a simulated plant) [s].
        max_horizon: an estimate predicted further than this from its last frame is stale [s].
        odometry_rate: the estimator node publishes each body's ``nav_msgs/Odometry`` (with the
            covariances) at this rate of plant time while something subscribes [Hz]; 0 = every
            step (robot_localization's ``frequency``: its default is 30 Hz).
    """

    payload_accel_noise: float = spec(0.03, **_POS, what='payload white acceleration noise in m/s^2/sqrt(Hz)')
    payload_accel_bias_noise: float = spec(0.15, **_POS, what='payload acceleration bias walk in m/s^3/sqrt(Hz)')
    payload_angular_accel_noise: float = spec(0.2, **_POS, what=(
        'payload white angular acceleration noise in rad/s^2/sqrt(Hz)'))
    payload_angular_accel_bias_noise: float = spec(1.5, **_POS, what=(
        'payload angular acceleration bias walk in rad/s^3/sqrt(Hz)'))
    uav_accel_noise: float = spec(0.03, **_POS, what='UAV white acceleration noise in m/s^2/sqrt(Hz)')
    uav_accel_bias_noise: float = spec(0.15, **_POS, what='UAV acceleration bias walk in m/s^3/sqrt(Hz)')
    position_noise: float = spec(0.001, **_POS, what='measured position noise per axis in m')
    attitude_noise: float = spec(math.radians(0.5), **_POS, what='measured attitude noise per axis in rad')
    initial_velocity: float = spec(0.5, **_POS, what='velocity uncertainty at the first frame in m/s')
    initial_angular_velocity: float = spec(1.0, **_POS, what='angular velocity uncertainty at the first frame in rad/s')
    initial_accel_bias: float = spec(1.0, **_POS, what='acceleration bias uncertainty at the first frame in m/s^2')
    initial_angular_accel_bias: float = spec(5.0, **_POS, what=(
        'angular acceleration bias uncertainty at the first frame in rad/s^2'))
    k_sigma: float = spec(3.0, **_POS, what='error bounds are k_sigma standard deviations')
    step: float = spec(0.001, **_POS, what='longest RK4 step of the predictor in s')
    actuator_lag: float = spec(0.0, lo=0.0, hi=1.0, what=(
        "the vehicles' motor lag the estimator's model applies to the commands, in s (0 = none); the "
        'controllers do not know it'))
    max_horizon: float = spec(0.1, **_POS, what='seconds of prediction after which an estimate is stale')
    odometry_rate: float = spec(50.0, lo=0.0, hi=10_000.0, what=(
        'Hz of plant time at which the estimator node publishes /estimator/<body>/odometry while something '
        'subscribes; 0 = every step'))

    def __post_init__(self):
        validate(self)       # the checks of a config file, for parameters built in code

    def check(self, sec: Section) -> None:
        """The predictor's step must fit in the horizon."""
        if self.step > self.max_horizon:
            raise sec.error('step', f'must be <= max_horizon ({self.max_horizon} s), got {self.step}; '
                            'a predictor step longer than the horizon never runs (lower step)')
