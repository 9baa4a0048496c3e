"""The `wmr-dashboard` command.

    wmr-dashboard [live] (--spawn | --connect URL | --save FILE.rrd)... [--robot ID]...
                  [--zenoh-connect EP]... [--zenoh-config FILE] [--duration S] [--idle-exit S]
                  [--runs NAME,... [--runs-stdin]] [--split-runs]
    wmr-dashboard figures EVAL.csv|RUN.rrd|TRACE.csv|SWEEP.csv... [--label NAME]... [--sweep] [--out DIR]
    wmr-dashboard screenshot FILE.rrd [--out PNG] [--size WxH] [--max-size PX] [--views DIR [--robot ID]]

`live` (the default) subscribes to `wmr/<robot>/**` (every robot without `--robot`) and logs
to Rerun; on exit it prints a JSON summary (samples per series) as its last stdout line.
`wmr-dashboard --help` lists the subcommands; `wmr-dashboard CMD --help` explains one.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import keys

COMMANDS = """subcommands:
  live        (the default) watch robots over Zenoh, log to a Rerun viewer and/or an .rrd
  figures     paper-style PNG figures + summary.md from .rrd recordings, wmr-eval/wmr-plant
              CSV runs, or a `wmr-eval --sweep` CSV (error distributions per controller)
  screenshot  render an .rrd in the headless Rerun viewer, once drawn, to a PNG

`wmr-dashboard CMD --help` for one command's options."""


def _live(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="wmr-dashboard", description="Watch wmr-slip robots live in Rerun "
                                "(`wmr-dashboard [live] ...`).", epilog=COMMANDS,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--spawn", action="store_true", help="open a Rerun viewer and stream to it")
    p.add_argument("--connect", metavar="URL", help="stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    p.add_argument("--save", metavar="FILE.rrd", type=Path, help="record to a file (no viewer needed)")
    p.add_argument("--robot", action="append", metavar="ID", help="robot id to watch (repeatable; default: all)")
    p.add_argument("--zenoh-connect", action="append", metavar="EP",
                   help="Zenoh endpoint to connect to (repeatable; default tcp/127.0.0.1:7447)")
    p.add_argument("--zenoh-config", type=Path, metavar="FILE", help="Zenoh JSON5 config file")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--idle-exit", type=float, metavar="S",
                   help="stop once the robots have been silent for S seconds (after sending something)")
    p.add_argument("--flush", type=float, default=0.05, metavar="S", help="log batch period [s]")
    p.add_argument("--runs", metavar="NAME,...", type=lambda s: [n for n in s.split(",") if n],
                   help="named runs (e.g. the controllers of wmr-demo), logged under /<robot>/<NAME>/ "
                        "and shown side by side, one column each")
    p.add_argument("--runs-stdin", action="store_true",
                   help="read `run NAME` lines on stdin: what arrives after one belongs to run NAME "
                        "(answered with `run NAME` on stdout once logged)")
    p.add_argument("--split-runs", action="store_true",
                   help="without --runs-stdin: each new controller (liveliness token) starts run `run-<n>`")
    a = p.parse_args(argv)
    if not (a.spawn or a.connect or a.save):
        p.error("choose at least one of --spawn, --connect URL, --save FILE.rrd")
    for r in a.robot or []:
        try:
            keys.check_robot_id(r)
        except ValueError as e:
            p.error(str(e))

    from .blueprint import dashboard_blueprint
    from .subscriber import LiveDashboard, Options
    from .viewer import open_recording

    rec = open_recording(save=a.save, spawn=a.spawn, connect=a.connect,
                         blueprint=dashboard_blueprint(a.robot or [], a.runs or []))
    dash = LiveDashboard(rec, Options(robots=a.robot, connect=a.zenoh_connect, zenoh_config=a.zenoh_config,
                                      flush_s=a.flush, duration_s=a.duration, idle_exit_s=a.idle_exit,
                                      runs=a.runs, runs_stdin=a.runs_stdin, split_runs=a.split_runs))
    summary = dash.run()
    rec.disconnect()
    print(json.dumps(summary), flush=True)
    return 0


def _figures(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="wmr-dashboard figures",
                                description="Paper-style PNG figures from CSV runs or .rrd recordings.")
    p.add_argument("runs", nargs="+", type=Path,
                   help="wmr-eval --csv files, .rrd recordings (every run in it: one per controller "
                        "of wmr-demo), wmr-plant --trace files (no reference there: no tracking "
                        "errors), or wmr-eval --sweep CSV files (detected by their header)")
    p.add_argument("--label", action="append", help="legend label per run, in order (default: the run's "
                   "name in the recording, the CSV's controller column, or the file name)")
    p.add_argument("--sweep", action="store_true", help="the files are wmr-eval --sweep CSVs (rows "
                   "merged): error distributions per controller, sweep.md")
    p.add_argument("--eval-from", type=float, default=0.0, metavar="S",
                   help="summary.md over t >= S [s] (a scenario's eval_from_s, as wmr-demo's table)")
    p.add_argument("--out", type=Path, default=Path("figures"), help="output directory")
    a = p.parse_args(argv)
    from . import sweep
    from .figures import make_figures
    from .series import load_all

    if a.sweep or all(sweep.is_sweep_csv(f) for f in a.runs):
        for f in sweep.make_sweep_figures(a.runs, a.out):
            print(f)
        return 0
    labels = a.label or []
    runs = []
    for f in a.runs:
        for r in load_all(f):
            if len(runs) < len(labels):
                r.label = labels[len(runs)]
            runs.append(r)
            if r.note:
                print(f"wmr-dashboard figures: {f}: {r.note}", file=sys.stderr)
    for f in make_figures(runs, a.out, a.eval_from):
        print(f)
    return 0


def _screenshot(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="wmr-dashboard screenshot",
                                description="Render a recording in the headless Rerun viewer, once drawn.")
    p.add_argument("rrd", type=Path)
    p.add_argument("--out", type=Path, default=Path("screenshot.png"))
    p.add_argument("--size", default="1600x900", help="viewer window, logical points")
    p.add_argument("--max-size", type=int, default=1600, help="longest side of the PNG [px]")
    p.add_argument("--views", type=Path, metavar="DIR", help="also one PNG per view here")
    p.add_argument("--robot", help="check that this robot's path, errors, torques and slip are "
                   "drawn (exit 1 if not; needs --views)")
    a = p.parse_args(argv)
    if a.robot and not a.views:
        p.error("--robot needs --views DIR")
    from .screenshot import screenshot

    cap = screenshot(a.rrd, a.out, a.size, a.max_size, views_dir=a.views)
    print(cap.viewer)
    if a.robot:
        from .viewer_check import not_drawn, panel_report

        missing = not_drawn(panel_report(cap.views, a.robot))
        if missing:
            print(f"not drawn: {', '.join(missing)}", file=sys.stderr)
            return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"live": _live, "figures": _figures, "screenshot": _screenshot}
    if argv and argv[0] in commands:
        return commands[argv[0]](argv[1:])
    if argv and not argv[0].startswith("-"):
        print(f"wmr-dashboard: unknown command {argv[0]!r}\n\n{COMMANDS}", file=sys.stderr)
        return 2
    return _live(argv)


if __name__ == "__main__":
    sys.exit(main())
