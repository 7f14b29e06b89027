"""`vrobot`: the command line. Each subcommand lives in its own module, imported only when it runs."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence

# subcommand -> (module, function taking the parsed args, one-line help, module's parser-adder)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "serve": ("server.serve_command", "run the Virtual Robot service (default: simulated inspection cell)"),
    "schema": ("server.schema_command", "print the JSON Schema of the teleop protocol, the cell file or the API"),
    "check-cell": ("server.check_cell_command", "validate a cell file; reach per arm and grasp (exit 1: invalid)"),
    "indices": ("server.indices_command", "RJ, Phi, CR, Reval and Q of every arm and grasp for an object pose"),
    "emulate-controller": (
        "server.backends.val3.controller_emulator_cli",
        "emulate a CS8 controller running staubli_val3_driver (simple_message on TCP)",
    ),
    "feasibility": (
        "server.feasibility_command",
        "the feasibility oracle: each arm's hold and grasp windows along a task, and how far handovers get",
    ),
    "replay": ("server.replay.replay_command", "re-drive a recorded session on simulated time; summary, compare"),
    "analyze": (
        "server.analysis.analyze_command",
        "§V from a recording: spectra, highest frequency, selection period",
    ),
    "tune": ("server.tuning.tune_command", "tune the hysteresis k and Eq. 12's A/B map over recorded sessions"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vrobot", description="Virtual Robot: several arms acting as one.")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    run: Callable[[argparse.Namespace], int] = args._run
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
