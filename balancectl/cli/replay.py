"""``balancectl replay``: messages and exit codes around :mod:`balancectl.viz.replay`."""

from __future__ import annotations

import time
from pathlib import Path

from rich.markup import escape

from balancectl.cli.exits import EXIT_OK
from balancectl.cli.exits import console as _console
from balancectl.cli.exits import failure as _failure


def replay_and_report(
    logs: list[Path],
    port: int,
    layout: str,
    save: Path | None,
    fps: float,
    speed: float,
    play: Path | None = None,
    compare: bool = False,
) -> int:
    console = _console()
    replay = None
    try:
        from balancectl.viz import replay as viz

        if play is not None:
            httpd = viz.serve_recording(play, port)
            print(f"playing {play} at {viz.recording_url(httpd)} (Ctrl-C to stop)", flush=True)
            try:
                while True:
                    time.sleep(3600)
            finally:
                httpd.shutdown()
        if not logs:
            console.print("[red]error:[/red] give a run log (run.h5), or --play RECORDING.viser")
            return 2
        if compare and len(logs) < 2:
            console.print(
                "[red]error:[/red] --compare needs two or more logs: replay --compare A.h5 B.h5"
            )
            return 2
        tracks = [viz.load_track(p) for p in logs]
        replay = viz.Replay(tracks, port=port, layout=layout, mesh_cell=0.004)
        for note in replay.notes():
            console.print(f"note: {escape(note)}")
        if save is not None:
            out = replay.save(save, fps=fps, speed=speed)
            size = out.stat().st_size / 1e6
            print(f"wrote {out} ({size:.1f} MB); play it: balancectl replay --play {out}")
            return EXIT_OK
        print(f"replay at {replay.url}/?{replay.camera_query()} (Ctrl-C to stop)", flush=True)
        replay.run_forever()
    except BaseException as exc:  # mapped to an exit code, or re-raised
        return _failure(console, exc, interrupted="replay stopped")
    finally:
        if replay is not None:
            replay.stop()
    return EXIT_OK
