"""`deploy-ros report RUN.mcap [--out DIR] [--compare OTHER.mcap]`: the offline HTML report of a
recorded run (PNG charts beside index.html), or of two runs side by side."""
from __future__ import annotations

from pathlib import Path

from deploy_ros.cli import InputError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "report", help="write the HTML report (with PNG charts) of a recorded run, or compare two",
        description="Read a run recorded by the recorder node (MCAP, ROS 2 profile) and write an offline "
                    "HTML report: chronology of steps, commands, acknowledgements and events; measured vs "
                    "expected fold angles and deployed size per arm and square loop with divergence periods "
                    "shaded; the structure in 3-D at every step end; step durations, peak divergence and "
                    "the verdict. With --compare, two runs side by side.")
    parser.add_argument("run", type=Path, metavar="RUN.mcap", help="the recording")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="directory for index.html and the charts (default: RUN-report beside the recording)")
    parser.add_argument("--compare", type=Path, metavar="OTHER.mcap", help="a second recording to set beside it")
    parser.set_defaults(func=run)


def run(args) -> int:
    from deploy_ros.recording.report import write_report
    from deploy_ros.recording.run_record import RunFileError, load_run

    records = []
    for param, path in (("RUN.mcap", args.run), ("--compare", args.compare)):
        if path is None:
            continue
        try:
            records.append(load_run(path))
        except RunFileError as error:
            raise InputError(param, str(error)) from None
    out = args.out or args.run.with_name(f"{args.run.stem}-report")
    try:
        report = write_report(records, out)
    except OSError as error:
        raise InputError("--out", f"cannot write the report into {out}: {error.strerror or error}") from None
    for record in records:
        for problem in record.problems:
            print(f"deploy-ros report: warning: {record.path.name}: {problem}")
    print(report)
    return 0
