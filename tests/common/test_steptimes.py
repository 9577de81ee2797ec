"""Step marks (cbf_transport_common.steptimes): hop latencies and pace from the marks of a
synthetic run whose timings are known."""

import json

import pytest

from cbf_transport_common.steptimes import StepTimes, hop_latencies, load_timing, pace


def synthetic(tmp_path, n_steps=50, period=0.005, rtf=2.0):
    """A plant, an allocator and two UAVs with fixed hop delays: 100 us plant->allocator,
    300 us allocator compute, 50/70 us allocator->UAV i, 20 us UAV compute, 40 us UAV->plant."""
    plant, alloc = StepTimes(), StepTimes()
    uavs = {1: StepTimes(), 2: StepTimes()}
    wall = 1000.0
    for k in range(n_steps):
        s = k * int(period * 1e9)
        t = wall + k * period / rtf
        plant.mark('state_tx', s, t)
        alloc.mark('state_rx', s, t + 100e-6)
        alloc.mark('cmd_tx', s, t + 400e-6)
        for i, d in ((1, 50e-6), (2, 70e-6)):
            uavs[i].mark('cmd_rx', s, t + 400e-6 + d)
            uavs[i].mark('thrust_tx', s, t + 420e-6 + d)
            plant.mark(f'thrust_rx_{i}', s, t + 460e-6 + d)
    plant.write(str(tmp_path), '/simulator')
    alloc.write(str(tmp_path), '/allocator')
    for i, u in uavs.items():
        u.write(str(tmp_path), f'/uav{i}/uav_controller')
    return load_timing(tmp_path)


def test_hops_are_the_differences_of_the_marks(tmp_path):
    h = hop_latencies(synthetic(tmp_path))
    assert h['plant_to_allocator'] == pytest.approx([100e-6] * 50, abs=1e-9)
    assert h['allocator_compute'] == pytest.approx([300e-6] * 50, abs=1e-9)
    assert sorted(h['allocator_to_uav']) == pytest.approx(sorted([50e-6] * 50 + [70e-6] * 50), abs=1e-9)
    assert h['uav_compute'] == pytest.approx([20e-6] * 100, abs=1e-9)
    assert h['uav_to_plant'] == pytest.approx([40e-6] * 100, abs=1e-9)


def test_pace_is_plant_time_over_wall_time(tmp_path):
    p = pace(synthetic(tmp_path, rtf=2.5))
    assert p['steps'] == 50
    assert p['rtf'] == pytest.approx(2.5, rel=1e-9)


def test_marks_keep_first_or_last_and_write_cpu(tmp_path):
    st = StepTimes()
    st.mark('a', 1, 1.0)
    st.mark('a', 1, 2.0)          # the first stays
    st.mark_last('b', 1, 5.0)
    st.mark_last('b', 1, 7.0)     # the latest wins
    st.mark_last('b', 2, 9.0)
    assert st.events['a'][1] == 1.0 and st.events['b'] == {1: 7.0, 2: 9.0}
    doc = json.loads(open(st.write(str(tmp_path), '/x')).read())
    assert doc['cpu'][0] is not None and doc['cpu'][1] >= doc['cpu'][0]
    assert load_timing(tmp_path / 'nothing') == {}
