"""Session-wide guards: no test starts ROS outside loopback discovery."""

import os

import pytest

# Set before anything imports rclpy: every ROS participant of the tests (this process and its
# children) discovers peers on loopback only. An explicit other range is refused.
_range = os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
if _range != 'LOCALHOST':
    raise pytest.UsageError(f'ROS_AUTOMATIC_DISCOVERY_RANGE={_range}: the tests only run with '
                            'LOCALHOST discovery; unset it')
# Each ROS test reserves its own domain (tests/rosutil.py); nothing uses the shared default.
os.environ.pop('ROS_DOMAIN_ID', None)


@pytest.fixture
def ros():
    """An isolated ROS context (own domain id, loopback discovery) with a spinning executor."""
    from rosutil import ros_domain
    with ros_domain() as ctx:
        yield ctx
