"""Where the recording goes: a spawned viewer, a running viewer (gRPC URL) and/or an .rrd file."""

from __future__ import annotations

from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

APPLICATION_ID = "wmr-slip"


def open_recording(
    *,
    save: Path | None = None,
    spawn: bool = False,
    connect: str | None = None,
    blueprint: rrb.Blueprint | None = None,
    recording_id: str | None = None,
) -> rr.RecordingStream:
    """A recording stream with every requested sink attached (at least one is required)."""
    if not (save or spawn or connect):
        raise ValueError("choose at least one of --spawn, --connect URL, --save FILE.rrd")
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    sinks: list = []
    if spawn:
        rec.spawn(connect=False)  # starts `rerun` listening on its default gRPC port
        sinks.append(rr.GrpcSink())
    if connect:
        sinks.append(rr.GrpcSink(connect))
    if save:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(save)))
    rec.set_sinks(*sinks, default_blueprint=blueprint)
    return rec
