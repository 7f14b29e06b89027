"""``vrobot schema``: the JSON Schemas of the /ws/teleop protocol and of the cell file, and the REST OpenAPI.

``vrobot schema protocol`` prints the protocol's (client and server messages, from
:mod:`server.teleop.messages`), ``vrobot schema cell`` the cell file's (:class:`config.schema.CellConfig`:
point a YAML editor at it, e.g. ``# yaml-language-server: $schema=docs/schema/cell.schema.json``, and it
completes and checks cell files), ``vrobot schema openapi`` the REST API's. ``--output DIR`` writes all three
there instead (``docs/schema/`` holds them; a test checks they are current).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

SCHEMA_FILES = {
    "protocol": "teleop-protocol.schema.json",
    "cell": "cell.schema.json",
    "openapi": "openapi.json",
}
"""Which schema goes in which file under ``--output``."""


def cell_json_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a cell file, as validated by :func:`config.loader.load_cell`."""
    from config.schema import CellConfig

    schema = CellConfig.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


def openapi_schema() -> dict[str, Any]:
    """The REST API's OpenAPI document, built from the routes without starting the service."""
    from fastapi import FastAPI

    from server.app import APP_DESCRIPTION, include_routes

    app = FastAPI(title="Virtual Robot", description=APP_DESCRIPTION, version="0.1.0")
    include_routes(app)
    return app.openapi()


def schema(kind: str) -> dict[str, Any]:
    """One schema by name (a key of :data:`SCHEMA_FILES`)."""
    if kind == "protocol":
        from server.teleop.messages import protocol_json_schema

        return protocol_json_schema()
    if kind == "cell":
        return cell_json_schema()
    if kind == "openapi":
        return openapi_schema()
    raise ValueError(f"unknown schema {kind!r}; one of {', '.join(SCHEMA_FILES)}")


def schema_text(kind: str) -> str:
    """The schema as the files hold it (indented, sorted keys, a final newline)."""
    return json.dumps(schema(kind), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("which", nargs="?", choices=tuple(SCHEMA_FILES), default="protocol", help="which schema")
    parser.add_argument("--output", type=Path, default=None, help="write every schema into this directory")


def run(args: argparse.Namespace) -> int:
    if args.output is None:
        sys.stdout.write(schema_text(args.which))
        return 0
    args.output.mkdir(parents=True, exist_ok=True)
    for kind, name in SCHEMA_FILES.items():
        (args.output / name).write_text(schema_text(kind), encoding="utf-8")
        print(f"wrote {args.output / name}")
    return 0
