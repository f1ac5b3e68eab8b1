"""Reading a recording back and what the report derives from it, on small files written here
(no DDS): steps and outcomes, divergence and hold periods, verdicts, damaged files, CLI errors."""
import pytest
from deploy_ros_msgs.msg import DivergenceChannel, DivergenceReport, SequenceEvent, SequenceState
from rclpy.serialization import serialize_message

from deploy_ros.cli.main import main as deploy_ros_main
from deploy_ros.model import topics
from deploy_ros.model.messages import DivergenceLevel
from deploy_ros.recording import analysis
from deploy_ros.recording.run_record import RunFileError, load_run
from deploy_ros.recording.writer import SEQUENCE_METADATA, RunWriter

SEQUENCE_YAML = """sequence:
  id: s
  steps:
  - {id: uncoil, kind: uncoil}
  - {id: release_set1, kind: release}
  - {id: tension, kind: tension}
checksum: sha256:0
"""
T0 = 1_700_000_000 * 10**9  # ns


def seconds(t):
    return T0 + int(t * 1e9)


def event(code, step_index, step_id=""):
    return topics.SEQUENCE_EVENTS.name, SequenceEvent(code=code, step_index=step_index, step_id=step_id)


def state(value, step_index=0, reason=""):
    return topics.SEQUENCE_STATE.name, SequenceState(state=value, step_index=step_index, reason=reason,
                                                          released_sets=["set1"] if value == SequenceState.COMPLETE else [])


def report(level, *flagged):
    channels = [DivergenceChannel(arm=arm, square=square, channel=channel, level=lvl)
                for arm, square, channel, lvl in flagged]
    return topics.DIVERGENCE.name, DivergenceReport(level=level, channels=channels)


def write_run(path, timed_messages, chunk_size=1024 * 1024):
    """A recording of (t s, (topic, message)) with the test sequence embedded."""
    writer = RunWriter(path, [(t.name, t.type) for t in topics.TOPICS], chunk_size=chunk_size)
    writer.add_metadata(SEQUENCE_METADATA, {"path": "s.yaml", "content": SEQUENCE_YAML})
    for t, (topic, message) in timed_messages:
        writer.submit(topic, serialize_message(message), seconds(t), seconds(t))
    writer.close()
    return path


ABORTED_RUN = [
    (0.0, state(SequenceState.READY)),
    (1.0, event("STEP_STARTED", 0, "uncoil")), (1.0, state(SequenceState.RUNNING)),
    (1.5, report(DivergenceLevel.OK)),
    (3.0, event("SETTLED", 0)), (3.0, event("STEP_STARTED", 1, "release_set1")),
    (3.0, state(SequenceState.RUNNING, 1)),
    (3.5, report(DivergenceLevel.WARN, (1, 1, "outer_fold", DivergenceLevel.WARN))),
    (3.6, report(DivergenceLevel.WARN, (1, 1, "outer_fold", DivergenceLevel.WARN))),
    (3.7, state(SequenceState.HOLD, 1)),
    (3.7, report(DivergenceLevel.FATAL, (1, 1, "outer_fold", DivergenceLevel.FATAL))),
    (3.8, report(DivergenceLevel.STALE)),
    (4.0, state(SequenceState.RUNNING, 1)),
    (4.0, report(DivergenceLevel.OK)),
    (5.0, event("SETTLE_TIMEOUT", 1)), (5.0, event("ABORTED", 1)),
    (5.0, state(SequenceState.ABORTED, 1, "not settled within 2 s")),
]


def test_steps_get_their_times_outcome_and_worst_level_from_the_events(tmp_path):
    record = load_run(write_run(tmp_path / "run.mcap", ABORTED_RUN))
    assert (record.origin_label, record.start_s, record.duration_s) == ("deployment start", -1.0, 5.0)
    steps = analysis.step_spans(record)
    assert [(s.id, s.kind, s.start, s.end, s.outcome) for s in steps] == [
        ("uncoil", "uncoil", 0.0, 2.0, "settled"),
        ("release_set1", "release", 2.0, 4.0, "settle timeout"),
        ("tension", "tension", None, None, "not run")]
    assert [s.worst_level for s in steps] == [DivergenceLevel.OK, DivergenceLevel.FATAL, None]
    assert steps[0].peak_residual is None  # no configurations recorded
    assert analysis.verdict(record) == "aborted at step 1 (): not settled within 2 s"


def test_divergence_periods_split_by_level_and_stale_covers_everything(tmp_path):
    record = load_run(write_run(tmp_path / "run.mcap", ABORTED_RUN))
    periods = [(round(p.start, 3), round(p.end, 3), p.level, p.arm, p.square, p.channel)
               for p in analysis.divergence_periods(record)]
    assert periods == [(2.5, 2.7, DivergenceLevel.WARN, 1, 1, "outer_fold"),
                       (2.7, 2.8, DivergenceLevel.FATAL, 1, 1, "outer_fold"),
                       (2.8, 3.0, DivergenceLevel.STALE, None, None, "")]
    assert [(h.start, h.end) for h in analysis.hold_periods(record)] == [(pytest.approx(2.7), 3.0)]


def test_a_run_the_recording_cut_short_is_unfinished(tmp_path):
    record = load_run(write_run(tmp_path / "run.mcap", ABORTED_RUN[:8]))
    steps = analysis.step_spans(record)
    assert steps[1].outcome == "unfinished when the recording ended" and steps[1].end == pytest.approx(2.5)
    assert analysis.verdict(record) == "not finished: last state RUNNING at step 1 ()"


def test_a_truncated_file_gives_what_came_before_the_cut(tmp_path):
    path = write_run(tmp_path / "run.mcap", ABORTED_RUN * 200, chunk_size=2048)
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    record = load_run(path)
    assert 0 < sum(record.counts.values()) < 200 * len(ABORTED_RUN)
    assert record.problems and "cut short or damaged" in record.problems[0]


@pytest.mark.parametrize("content, reason", [(None, "no such file"), (b"", "not an MCAP file"),
                                             (b"PK\x03\x04 a zip, not a recording", "not an MCAP file")])
def test_what_is_not_a_recording_is_refused(tmp_path, content, reason):
    path = tmp_path / "run.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(RunFileError, match=reason):
        load_run(path)


@pytest.mark.parametrize("option", ["RUN", "--compare"])
def test_report_of_a_missing_or_corrupt_file_exits_2_naming_it(tmp_path, capsys, option):
    good = write_run(tmp_path / "good.mcap", ABORTED_RUN)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x00" * 64)
    argv = ["report", str(bad)] if option == "RUN" else ["report", str(good), "--compare", str(bad)]
    assert deploy_ros_main(argv + ["--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert f"deploy-ros report: error: {'RUN.mcap' if option == 'RUN' else '--compare'}:" in error
    assert "not an MCAP file" in error
    assert deploy_ros_main(["report", str(tmp_path / "missing.mcap")]) == 2
    assert "missing.mcap: no such file" in capsys.readouterr().err


def test_two_runs_compared_side_by_side_have_every_chart_each(tmp_path):
    first = write_run(tmp_path / "a.mcap", ABORTED_RUN)
    second = write_run(tmp_path / "b.mcap", ABORTED_RUN[:7])
    out = tmp_path / "compare"
    assert deploy_ros_main(["report", str(first), "--compare", str(second), "--out", str(out)]) == 0
    page = (out / "index.html").read_text(encoding="utf-8")
    for run in ("runa_", "runb_"):
        for chart in ("chronology", "inner_fold_deg", "outer_fold_deg", "strip_rotation_deg", "deployed_size",
                      "structure_at_step_ends"):
            assert f'<img src="{run}{chart}.png"' in page and (out / f"{run}{chart}.png").is_file()
    assert '<img src="comparison.png"' in page
    assert "aborted at step 1" in page and "not finished: last state RUNNING" in page


def test_gaps_on_the_topics_published_all_the_time_are_named_and_shown_in_the_report(tmp_path):
    beat = [(t / 10, report(DivergenceLevel.OK)) for t in range(0, 100) if not 30 <= t < 62]  # 10 Hz, 3.3 s out
    beat += [(t / 2, state(SequenceState.RUNNING)) for t in range(0, 20) if t not in (8, 9)]  # 2 Hz, 1.5 s out
    record = load_run(write_run(tmp_path / "run.mcap", [(1.0, event("STEP_STARTED", 0, "uncoil"))] + beat))
    gaps = analysis.silences(record)
    assert [(g.topic, round(g.start, 2), round(g.end, 2)) for g in gaps] == [(topics.DIVERGENCE.name, 1.9, 5.2)]
    assert [(g.topic, round(g.start, 2), round(g.end, 2)) for g in analysis.silences(record, 1.0)] == [
        (topics.DIVERGENCE.name, 1.9, 5.2), (topics.SEQUENCE_STATE.name, 2.5, 4.0)]
    out = tmp_path / "report"
    assert deploy_ros_main(["report", str(tmp_path / "run.mcap"), "--out", str(out)]) == 0
    page = (out / "index.html").read_text(encoding="utf-8")
    assert "<td>/deploy/divergence</td><td class=\"num\">1.90</td><td class=\"num\">5.20</td>" in page
    assert "1 gap longer than 1.5 s" in page
