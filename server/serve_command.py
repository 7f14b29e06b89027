"""``vrobot serve``: run the service (uvicorn) on a cell, optionally playing a demo trajectory."""

from __future__ import annotations

import argparse
import logging
import sys

from config.loader import DEFAULT_CELL, CellConfigError, load_cell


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
        "--selection-in-thread",
        action="store_true",
        help="run the evaluator in a thread of the service instead of its worker process (for comparison)",
    )


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from server.app import create_app, resolve_token
    from server.http_server import server_config

    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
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
    )
    if generated:
        print(f"operator token (generated for this run): {token}")
    print(f"recording into {recorder.planned_path()}" if recorder is not None else "not recording (--no-record)")
    print(f"Virtual Robot on http://{host}:{port} (API docs /docs, teleop ws://{host}:{port}/ws/teleop)")
    uvicorn.Server(server_config(app, host=host, port=port, log_level=args.log_level)).run()
    return 0


if __name__ == "__main__":  # `python -m server.serve_command …` (same as `vrobot serve …`)
    _parser = argparse.ArgumentParser(prog="vrobot serve")
    add_arguments(_parser)
    sys.exit(run(_parser.parse_args()))
