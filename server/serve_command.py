"""``vrobot serve``: run the service (uvicorn) on a cell, optionally playing a demo trajectory.

Clean stop: SIGINT (Ctrl-C) and SIGTERM end uvicorn's serving; the app's lifespan then holds the Virtual Robot
(every arm's backend stops where it is: STOP to a val3 controller), stops the selection worker and the
backends, and the command exits 0 without a traceback. A second SIGINT during that shutdown forces uvicorn to
exit at once (still 0); the backends have already been told to hold by then.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from types import FrameType

from config.loader import DEFAULT_CELL, CellConfigError, load_cell
from server.log_format import LOG_FORMATS, configure_logging, uvicorn_log_config

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cell", default=DEFAULT_CELL, help="built-in cell name (inspection, pipe) or YAML path")
    parser.add_argument("--demo", choices=("pipe", "inspection"), default=None, help="play a built-in trajectory")
    parser.add_argument("--host", default=None, help="listen address (default: the cell's, 127.0.0.1)")
    parser.add_argument("--port", type=int, default=None, help="HTTP/WebSocket port (default: the cell's, 8000)")
    parser.add_argument("--no-viewer", action="store_true", help="do not start the viser console")
    parser.add_argument("--token", default=None, help="operator token (default: VROBOT_TOKEN, the cell's, or new)")
    parser.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"))
    parser.add_argument(
        "--record-dir", default="runs", help="record the session (MCAP) into this directory (default: runs/)"
    )
    parser.add_argument("--no-record", action="store_true", help="do not record the session")
    parser.add_argument(
        "--record-max-file-mb", type=float, default=256.0, help="a recording part's size cap [MiB] (then rotates)"
    )
    parser.add_argument(
        "--record-keep-mb", type=float, default=4096.0, help="all recordings together [MiB]; oldest deleted"
    )
    parser.add_argument(
        "--record-keep-days", type=float, default=30.0, help="recordings older than this are deleted [days]"
    )
    parser.add_argument(
        "--log-format", default="text", choices=LOG_FORMATS, help="log lines as text, or one JSON object each"
    )
    parser.add_argument(
        "--selection-in-thread",
        action="store_true",
        help="run the evaluator in a thread of the service instead of its worker process (for comparison)",
    )


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from server.app import create_app, resolve_token
    from server.http_server import server_config

    configure_logging(args.log_level, args.log_format)
    try:
        cell = load_cell(args.cell)
    except CellConfigError as e:
        print(e, file=sys.stderr)
        return 2
    token, generated = resolve_token(cell, args.token)
    recorder = None
    if not args.no_record:
        from server.recording import RecordingLimits, SessionRecorder

        limits = RecordingLimits(
            max_file_bytes=int(args.record_max_file_mb * 2**20),
            keep_bytes=int(args.record_keep_mb * 2**20),
            keep_age_s=args.record_keep_days * 86400.0,
        )
        recorder = SessionRecorder(args.record_dir, limits=limits)
    host = args.host or cell.server.host
    port = args.port or cell.server.port
    app = create_app(
        cell,
        token=token,
        demo=args.demo,
        viewer=not args.no_viewer,
        viewer_host=host,
        selection_worker=not args.selection_in_thread,
        recorder=recorder,
        freeze_heap=True,
    )
    if generated:
        print(f"operator token (generated for this run): {token}")
    print(f"recording into {recorder.planned_path()}" if recorder is not None else "not recording (--no-record)")
    print(f"Virtual Robot on http://{host}:{port} (API docs /docs, teleop ws://{host}:{port}/ws/teleop)")
    config = server_config(
        app, host=host, port=port, log_level=args.log_level, log_config=uvicorn_log_config(args.log_format)
    )
    stop_signals: list[int] = []

    def note_stop_signal(signum: int, frame: FrameType | None) -> None:
        # uvicorn handles the signal while it serves, then re-raises it to the handler it found (this one):
        # the default ones would end the process with a KeyboardInterrupt traceback or status -15
        stop_signals.append(signum)

    previous = {sig: signal.signal(sig, note_stop_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        uvicorn.Server(config).run()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if stop_signals:
        logger.info("stopped by %s: arms held, service shut down", signal.Signals(stop_signals[0]).name)
    return 0


if __name__ == "__main__":  # `python -m server.serve_command …` (same as `vrobot serve …`)
    _parser = argparse.ArgumentParser(prog="vrobot serve")
    add_arguments(_parser)
    sys.exit(run(_parser.parse_args()))
