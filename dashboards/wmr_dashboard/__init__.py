"""wmr-dashboard: watch wmr-slip robots live in Rerun, save recordings, draw paper-style figures.

Modules, one concern each:

- `errors`, `messages`, `codec`: the wire protocol (a pure-Python mirror of `protocol/`).
- `keys`: Zenoh key expressions.
- `batcher`: decoded messages → per-robot columns, flushed in batches.
- `rerun_log`: columns → Rerun entities on the `sim_time` timeline.
- `blueprint`: the viewer layout.
- `subscriber`: the Zenoh session feeding the batcher.
- `recording`: reading a saved `.rrd` back as plain arrays.
- `series`: loading a CSV or `.rrd` run into one table of named series.
- `figures`: PNG figures like the paper's.
- `screenshot`: a headless picture of the real viewer.
- `cli`: the `wmr-dashboard` command.
"""

__version__ = "0.1.0"
