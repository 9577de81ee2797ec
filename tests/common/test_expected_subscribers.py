"""Who a publisher waits for before its first message: with the estimator in the graph a UAV's
thrust has two controllers' readers (the plant and the estimator), so the UAV cannot take the
estimator and the recorder for the plant (a first thrust lost, a stalled lockstep start)."""

from rosutil import CONFIG

from cbf_transport_common.graph import expected_subscribers
from cbf_transport_scenario.scenario_file import load_config


def test_the_thrust_waits_for_the_estimator_too():
    assert expected_subscribers('thrust_command', 3, record=False) == 1
    assert expected_subscribers('thrust_command', 3, record=True) == 2
    assert expected_subscribers('thrust_command', 3, record=True, estimator=True) == 3
    assert expected_subscribers('team_state', 3, record=True, estimator=True) == 5


def test_the_scenario_says_when_the_estimator_is_in_the_graph():
    assert load_config(CONFIG / 'paper_lab.yaml').node_params('uav')['graph']['estimator'] is True
    assert load_config(CONFIG / 'paper.yaml').node_params('uav')['graph']['estimator'] is False
