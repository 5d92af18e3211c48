"""The ``ameca-sim`` command line: one module per command group. A handler parses its arguments,
calls one library function and prints; the function is the Python API.

Every subcommand writes into the folder given by ``--out``; bad input ends with one line on
stderr naming the problem and exit status 2.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from control.cli import bench, clinical, hardware, learning, physical, videos
from control.cli.common import Parser

GROUPS = (videos, physical, clinical, learning, hardware, bench)


def build_parser() -> Parser:
    parser = Parser(prog="ameca-sim", description="MuJoCo twin of the Ameca head and the controller that times "
                    "its screening interviews (PHQ-8, PCL-C): demo, interviews, videos, training, studies, wear "
                    "reports, transfer tests, benchmarks.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for group in GROUPS:
        group.add_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, KeyError, OSError, RuntimeError) as exc:
        # Library errors carry a message naming the file, command or value at fault.
        text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
        message = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
        print(f"ameca-sim: error: {message}", file=sys.stderr)
        return 2
