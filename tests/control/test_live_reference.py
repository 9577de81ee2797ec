"""The live reference (issue 13 item 4): a path sent during a run is checked, scheduled and spliced
in (``live_reference.py``); a bad one is rejected with the reason and changes nothing."""

import math
from pathlib import Path

import numpy as np
import pytest

from cbf_transport_common import conversions as cv
from cbf_transport_common.states import PathAnswer, PathSegment
from cbf_transport_common.system import SystemParams
from cbf_transport_control.curves import Figure8
from cbf_transport_control.live_reference import TRANSITIONS, ReferenceSwitcher, path_from_request, request_from_path
from cbf_transport_control.params import ControllerParams
from cbf_transport_control.path_feasibility import FeasibilityLimits, check
from cbf_transport_control.polynomial_paths import PolynomialPath, splice, waypoint_times
from cbf_transport_control.reference import TimeScaled, samples_of
from cbf_transport_control.trajectories import Line

ROOT = Path(__file__).resolve().parents[2]
LIMITS = FeasibilityLimits.from_params(SystemParams(), ControllerParams.preset('robust'))
WPS = [[0, 0, 0], [1.0, 0.8, 0.3], [2.0, 0.0, 0.5], [2.5, -1.0, 0.5]]
YAWS = [0.0, 0.3, 0.6, 0.6]
QUANTITIES = ('x', 'v', 'a', 'j', 'yaw', 'yaw_rate', 'yaw_acc')
S = 1_000_000_000


def waypoint_path(speed=0.5, scale=1.0):
    w = np.array(WPS) * scale
    return PolynomialPath.through(waypoint_times(w, YAWS, speed, 0.5, 1.0), w, YAWS)


def moving():
    """The current reference of most tests: a line at 0.4 m/s, yaw 0.2 rad."""
    return Line([0.0, 0.0, 0.0], [0.4, 0.1, 0.0], 0.2)


def same(r1, r2, tol=0.0):
    for q in QUANTITIES:
        np.testing.assert_allclose(getattr(r1, q), getattr(r2, q), rtol=0, atol=tol, err_msg=q)


def test_request_round_trip_and_message_round_trip():
    p = waypoint_path()
    req = request_from_path(p, id=5, start_ns=3 * S, transition=2.0, relative=True)
    q = path_from_request(req)
    for t in np.linspace(-1.0, p.horizon + 1.0, 37):
        same(q.at(t), p.at(t), 1e-9)
    back = cv.path_request_of(cv.path_segments_msg(req, 7))
    assert (back.id, back.start_ns, back.transition, back.relative) == (5, 3 * S, 2.0, True)
    for a, b in zip(back.segments, req.segments):
        assert a.duration == b.duration
        for axis in ('x', 'y', 'z', 'yaw'):
            np.testing.assert_array_equal(getattr(a, axis), getattr(b, axis))
    ans = PathAnswer(11, 5, True, 'note', 2 * S, 1.5, 3 * S + 5, 9 * S, 1.25)
    assert cv.path_answer_of(cv.path_status_msg(ans)) == ans


def test_vectorised_samples_equal_the_scalar_evaluation():
    p = waypoint_path()
    sp = splice(Figure8([6.0, 3.0], 16.0), p, 5.0, 2.0)
    ts = np.linspace(-0.5, 30.0, 311)
    for traj in (p, sp, TimeScaled(p, 1.7)):
        a, yaw, rate, acc = samples_of(traj, ts)
        refs = [traj.at(float(t)) for t in ts]
        np.testing.assert_allclose(a, [r.a for r in refs], atol=1e-12)
        np.testing.assert_allclose(yaw, [r.yaw for r in refs], atol=1e-12)
        np.testing.assert_allclose(rate, [r.yaw_rate for r in refs], atol=1e-12)
        np.testing.assert_allclose(acc, [r.yaw_acc for r in refs], atol=1e-12)


def test_accepted_path_switches_at_the_start_time_continuously():
    base, p = moving(), waypoint_path()
    sw = ReferenceSwitcher(base, LIMITS)
    ans = sw.submit(request_from_path(p, 1, 2 * S), S)
    assert ans.accepted, ans.reason
    assert ans.switch_ns == 2 * S and ans.transition in TRANSITIONS
    assert ans.path_start_ns == 2 * S + round(ans.transition * 1e9)
    assert ans.path_end_ns == ans.path_start_ns + round((p.horizon - p.times[0]) * 1e9)
    assert ans.stamp_ns == S and 'shortest feasible' in ans.reason
    for t in (0.0, 1.0, 1.999999):                     # before the switch: the old reference, unchanged
        same(sw.at(t), base.at(t))
    t1 = ans.path_start_ns * 1e-9
    for tau in (0.0, 0.7, 3.3, p.horizon, p.horizon + 5.0):   # after the transition: the path, shifted
        same(sw.at(t1 + tau), p.at(tau), 1e-9)
    for t in (2.0, t1):                                # continuous at both ends of the transition
        same(sw.at(t - 1e-9), sw.at(t + 1e-9), 1e-6)
    assert check(sw.reference, LIMITS, 2.0, t1).ok
    # the shortest: every shorter candidate breaks a limit
    for d in TRANSITIONS[:TRANSITIONS.index(ans.transition)]:
        new = path_from_request(request_from_path(p), 2.0 + d)
        assert not check(splice(base, new, 2.0, d), LIMITS, 2.0, 2.0 + d).ok


def test_given_transition_and_relative_path():
    base, p = moving(), waypoint_path()
    sw = ReferenceSwitcher(base, LIMITS)
    ans = sw.submit(request_from_path(p, 2, 3 * S, transition=4.0, relative=True), None)
    assert ans.accepted and ans.transition == 4.0 and ans.stamp_ns == 0
    here = base.at(3.0)
    np.testing.assert_allclose(sw.at(7.0).x, here.x + 2.0 * here.v + p.at(0.0).x, atol=1e-12)
    np.testing.assert_allclose(sw.at(8.5).x - sw.at(7.0).x, p.at(1.5).x - p.at(0.0).x, atol=1e-9)


def test_as_soon_as_possible_switches_at_the_last_step():
    sw = ReferenceSwitcher(moving(), LIMITS)
    ans = sw.submit(request_from_path(waypoint_path(), 3, 0), 1_234_000_000)
    assert ans.accepted and ans.switch_ns == 1_234_000_000
    same(sw.at(1.234), moving().at(1.234), 1e-12)


def test_the_decision_does_not_depend_on_when_the_request_arrived():
    req = request_from_path(waypoint_path(), 4, 5 * S)
    a, b = ReferenceSwitcher(moving(), LIMITS), ReferenceSwitcher(moving(), LIMITS)
    ra, rb = a.submit(req, None), b.submit(req, 4_990_000_000)
    assert (ra.switch_ns, ra.transition, ra.path_end_ns) == (rb.switch_ns, rb.transition, rb.path_end_ns)
    for t in np.linspace(0.0, 25.0, 101):
        same(a.at(t), b.at(t))


def rejected(sw, req, now, *words):
    before = sw.reference
    ans = sw.submit(req, now)
    assert not ans.accepted
    for w in words:
        assert w in ans.reason, ans.reason
    assert sw.reference is before                      # the current path is kept
    return ans


def test_rejections_name_the_problem_and_keep_the_current_path():
    p = waypoint_path()
    sw = ReferenceSwitcher(moving(), LIMITS)
    rejected(sw, request_from_path(p, 1, 2 * S), 2 * S, 'not later than', 't = 2.000 s', 'or 0')
    rejected(sw, request_from_path(waypoint_path(speed=4.0, scale=3.0), 2, 3 * S), S,
             'too aggressive', 'at path time', 'exceeds its limit', 'times slower', '(segment 1, 0 to',
             'current path is kept')
    rejected(sw, request_from_path(p, 3, 3 * S, transition=0.3), S, 'transition of 0.3 s', 'longer transition')
    rejected(sw, request_from_path(p, 4, 3 * S, transition=-1.0), S, 'transition -1.0 s')
    c = p.poly.coeffs.copy()
    c[:, 0, 0] += 40.0                                                   # the same path 40 m away
    far = request_from_path(PolynomialPath(p.times, c), 5, 3 * S)
    rejected(sw, far, S, 'no transition of 8 s or less', 'nearer')
    bad = request_from_path(p, 6, 3 * S)
    bad.frame_id = 'map'
    rejected(sw, bad, S, "frame_id is 'map'", "'world'")
    bad = request_from_path(p, 7, 3 * S)
    bad.segments[1].y[0] += 0.01                                         # a step at a join
    rejected(sw, bad, S, 'y position jumps', 'segments 1 and 2')
    bad = request_from_path(p, 8, 3 * S)
    bad.segments[2].yaw[0] += 2 * math.pi                                # a wrapped yaw
    rejected(sw, bad, S, 'yaw jumps', 'unwrapped')
    bad = request_from_path(p, 9, 3 * S)
    bad.segments[-1].x[1] += 0.01                                        # a kink at the last join
    rejected(sw, bad, S, 'x velocity jumps', f'segments {len(p.times) - 2} and {len(p.times) - 1}')
    end = request_from_path(p, 10, 3 * S)
    end.segments = end.segments[:1]                                      # ends mid-way, moving
    rejected(sw, end, S, 'does not end at rest', 'velocity')
    bad = request_from_path(p, 11, 3 * S)
    bad.segments[0].z[3] = float('nan')
    rejected(sw, bad, S, 'segment 1: z', 'not a finite number')
    bad = request_from_path(p, 12, 3 * S)
    bad.segments[0].duration = 0.0
    rejected(sw, bad, S, 'segment 1: duration')
    bad = request_from_path(p, 13, 3 * S)
    bad.segments[0].x = np.zeros(17)
    rejected(sw, bad, S, 'x has 17 coefficients')
    bad = request_from_path(p, 14, 3 * S)
    bad.segments = []
    rejected(sw, bad, S, 'has 0 segments')
    assert [a.id for a in sw.answers] == list(range(1, 15)) and sw.scheduled == []


def test_feasibility_modes_for_live_paths():
    fast = waypoint_path(speed=2.0, scale=2.0)
    req = request_from_path(fast, 1, 2 * S)
    scaled = ReferenceSwitcher(moving(), LIMITS, 'time_scale')
    ans = scaled.submit(req, S)
    assert ans.accepted and ans.time_scale > 1.0 and 'times slower' in ans.reason
    total = fast.horizon - fast.times[0]
    assert ans.path_end_ns - ans.path_start_ns == round(total * ans.time_scale * 1e9)
    assert check(scaled.reference, LIMITS, 2.0, ans.path_end_ns * 1e-9).ok
    warn = ReferenceSwitcher(moving(), LIMITS, 'warn')
    ans = warn.submit(req, S)
    assert ans.accepted and ans.time_scale == 1.0 and 'flown as sent' in ans.reason
    assert not check(warn.reference, LIMITS, 2.0, ans.path_end_ns * 1e-9).ok


def test_a_later_request_with_an_earlier_switch_supersedes_one_not_begun():
    p = waypoint_path()
    sw = ReferenceSwitcher(moving(), LIMITS)
    a = sw.submit(request_from_path(p, 1, 6 * S), S)
    b = sw.submit(request_from_path(p, 2, 3 * S, relative=True), S)
    assert a.accepted and b.accepted and 'supersedes path 1' in b.reason
    only_b = ReferenceSwitcher(moving(), LIMITS)
    only_b.submit(request_from_path(p, 2, 3 * S, relative=True), S)
    for t in np.linspace(0.0, 30.0, 61):
        same(sw.at(t), only_b.at(t))
    c = sw.submit(request_from_path(p, 3, 20 * S, relative=True), S)     # after b's switch: chained
    assert c.accepted and 'supersedes' not in c.reason
    same(sw.at(10.0), only_b.at(10.0))
    assert [i for i, _ in sw.scheduled] == [2, 3]


def test_allocator_follows_the_replaced_reference(tmp_path):
    """Allocator.replace_reference decides at the last step computed, and its steps use the new
    reference (the status carries it)."""
    import yaml

    from cbf_transport_inprocess import closed_loop as rr
    f = tmp_path / 'line.yaml'
    f.write_text(yaml.safe_dump({'trajectory': {'type': 'line', 'velocity': [0.3, 0.0, 0.0]}, 'run': {'duration': 0.5}}))
    cfg = rr.load(f)
    from cbf_transport_control.allocator import Allocator
    alloc = Allocator(cfg.system, cfg['controller'], cfg['trajectory'])
    assert alloc.replace_reference(request_from_path(waypoint_path(), 1, 0)).switch_ns == 0
    res = rr.run(cfg, live=[(0.2, request_from_path(waypoint_path(), 2, 300_000_000))])
    (ans,) = res.path_answers
    assert ans.accepted and ans.stamp_ns == 195_000_000          # the step before t = 0.2 s
    sw = ReferenceSwitcher(cfg['trajectory'], LIMITS)
    sw.submit(request_from_path(waypoint_path(), 2, 300_000_000), None)
    np.testing.assert_array_equal(res.x_ref, [sw.at(t).x for t in res.t])
    line = Line([0, 0, 0], [0.3, 0, 0])
    np.testing.assert_array_equal(res.x_ref[res.t < 0.3], [line.at(t).x for t in res.t[res.t < 0.3]])
    assert not np.allclose(res.x_ref[-1], line.at(res.t[-1]).x)       # the transition has begun


def test_segment_coefficients_of_any_length():
    """Axes of one segment may have different numbers of coefficients (a constant z, a cubic x)."""
    from cbf_transport_common.states import PathRequest
    septic = np.array([0, 0, 0, 0, 35 / 16, -84 / 32, 70 / 64, -20 / 128])   # smoothstep7(s / 2): rest to rest
    seg = PathSegment(2.0, septic, np.array([1.0]), np.array([0.5]), np.array([0.0, 0.1]))
    with pytest.raises(ValueError, match='yaw rate at the end'):
        path_from_request(PathRequest(1, 0, 0.0, False, [seg]))
    seg.yaw = np.array([0.3])
    p = path_from_request(PathRequest(1, 0, 0.0, False, [seg]))
    r = p.at(1.0)
    np.testing.assert_allclose(r.x, [0.5, 1.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(r.v, [140 / 128, 0.0, 0.0], atol=1e-12)
    assert r.yaw == 0.3
