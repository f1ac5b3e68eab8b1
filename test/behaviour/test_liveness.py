"""The sequencer's liveness watch: silent sources by the stamp of their newest accepted report,
and the ActuatorStatus reports it refuses."""
import math

import pytest

from deploy_ros.model.messages import ActuatorState, ActuatorStatus
from deploy_ros.sequencing.liveness import STATUS_MAX_AGE_S, LivenessWatch, describe_silent

SETS = {"set1": ["set1_arm0", "set1_arm1"]}


def status(stamp_s=100.0, actuator_id="set1_arm0", set_id="set1", state=ActuatorState.SAFE):
    return ActuatorStatus(stamp_s, actuator_id, set_id, state, last_command_id=0)


def test_silent_sources_by_the_stamp_of_their_last_report():
    watch = LivenessWatch(timeout_s=1.0)
    watch.seen("a", 10.0, now=10.0)
    watch.seen("b", 9.5, now=10.0)  # arrived 0.5 s old: heard at 9.5
    watch.seen("a", 9.0, now=10.0)  # an older report does not make it look silent either
    silent = watch.silent(["a", "b", "c"], 10.8)
    assert silent == {"b": pytest.approx(1.3), "c": None}
    assert describe_silent(silent) == "b (silent 1.3 s), c (never reported)"
    assert LivenessWatch(0.0).silent(["c"], 100.0) == {}  # 0 = not watched


@pytest.mark.parametrize("report, reason", [
    (status(stamp_s=math.nan), "not finite"),
    (status(stamp_s=100.6), "0.600 s in the future"),
    (status(stamp_s=100.0 - STATUS_MAX_AGE_S - 0.1), "stale"),
    (status(state=9), "unknown state 9"),
    (status(actuator_id="set9_arm0"), "unknown actuator 'set9_arm0'"),
    (status(set_id="set2"), "names set 'set2', but it belongs to 'set1'"),
])
def test_bad_status_reports_are_refused_with_the_reason(report, reason):
    assert reason in LivenessWatch(1.0).check_status(report, SETS, now=100.0)


def test_repeated_or_out_of_order_status_is_refused():
    watch = LivenessWatch(1.0)
    assert watch.check_status(status(99.0), SETS, now=100.0) is None
    watch.seen("set1_arm0", 99.0, now=100.0)
    assert "repeated or out of order" in watch.check_status(status(99.0), SETS, now=100.0)
    assert watch.check_status(status(99.0, actuator_id="set1_arm1"), SETS, now=100.0) is None
    assert watch.check_status(status(99.0, actuator_id="set9_arm0"), None, now=100.0) is None  # no sequence yet


def test_release_instants_keep_the_first_released_report_and_refuse_bad_ones():
    from deploy_ros.model.messages import ActuatorState, ActuatorStatus
    from deploy_ros.sequencing.liveness import ReleaseInstants

    releases = ReleaseInstants({"set1": ["a0", "a1"]})
    status = lambda t, state, actuator="a0": ActuatorStatus(t, actuator, "set1", state, 1)  # noqa: E731
    assert releases.update(status(9.0, ActuatorState.ARMED), 10.0) == (None, False)
    assert releases.update(status(9.5, ActuatorState.RELEASED), 10.0) == (None, True)
    assert releases.update(status(10.0, ActuatorState.RELEASED), 10.5) == (None, False)  # periodic repeat
    assert releases.instant("a0") == 9.5 and releases.instant("a1") is None
    reason, released = releases.update(status(12.0, ActuatorState.RELEASED, "a1"), 10.5)
    assert "in the future" in reason and not released and releases.instant("a1") is None
    reason, _ = releases.update(status(10.4, ActuatorState.RELEASED, "zz"), 10.5)
    assert "unknown actuator" in reason


def test_released_is_implausible_from_an_actuator_never_fired():
    watch, released = LivenessWatch(1.0), status(state=ActuatorState.RELEASED)
    refused = watch.check_status(released, SETS, now=100.0, fired=lambda actuator: False)
    assert refused == "implausible: set1_arm0 reports RELEASED though it was never FIREd"
    assert watch.check_status(released, SETS, now=100.0, fired=lambda actuator: actuator == "set1_arm0") is None
    assert watch.check_status(status(), SETS, now=100.0, fired=lambda actuator: False) is None  # SAFE is plausible
