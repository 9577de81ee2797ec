"""StepSync pairs messages of one step by stamp."""

from cbf_transport_common.sync import StepSync


def test_steps_complete_in_stamp_order_whatever_the_arrival_order():
    s = StepSync({'a', 'b'})
    s.put(20, 'b', 2)
    s.put(10, 'b', 1)
    assert s.pop_ready() is None
    s.put(20, 'a', 2)
    assert s.pop_ready() is None          # step 10 is older and incomplete: lockstep waits
    s.put(10, 'a', 1)
    assert s.pop_ready() == (10, {'a': 1, 'b': 1})
    assert s.pop_ready() == (20, {'a': 2, 'b': 2})
    assert s.pop_ready() is None


def test_late_duplicates_are_refused():
    s = StepSync({'a'})
    s.put(10, 'a', 1)
    assert s.pop_ready() == (10, {'a': 1})
    assert s.put(10, 'a', 9) is False
    assert s.put(5, 'a', 9) is False
    assert s.pop_ready() is None


def test_realtime_takes_the_newest_complete_step_and_drops_older():
    s = StepSync({'a', 'b'})
    s.put(10, 'a', 1)
    s.put(20, 'a', 2)
    s.put(20, 'b', 2)
    assert s.pop_ready(in_order=False) == (20, {'a': 2, 'b': 2})
    assert s.pending == {} and s.dropped == 1


def test_memory_is_bounded_and_missing_is_reported():
    s = StepSync({'a', 'b'}, keep=3)
    for k in range(10):
        s.put(k, 'a', k)
    assert len(s.pending) == 3 and s.dropped == 7
    assert s.missing() == {'b'}
    s.set_slots({'a'})
    assert s.pop_ready() == (7, {'a': 7})
