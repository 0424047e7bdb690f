"""`grammarc schema machine|scenario [-o FILE]`: JSON Schemas of the exchanged files."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    from ..schemas import SCHEMAS

    listed = "; ".join(f"{name}: {what}" for name, (_, what) in SCHEMAS.items())
    p = sub.add_parser("schema", help="print the JSON Schema of a compiled machine or a scenario",
                       description=f"Print a JSON Schema (draft 2020-12), generated from the "
                                   f"runtime's pydantic models. {listed}.")
    p.add_argument("name", choices=sorted(SCHEMAS), metavar="NAME",
                   help=f"one of: {', '.join(sorted(SCHEMAS))}")
    p.add_argument("-o", "--output", metavar="FILE", default="-",
                   help="where to write (default: standard output)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Write the schema."""
    from ..schemas import schema_text
    from .common import output_problem

    if args.output != "-":
        why = output_problem(args.output, "the schema")
        if why is not None:
            print(f"grammarc: error: {why}", file=sys.stderr)
            return 2
    text = schema_text(args.name)
    if args.output == "-":
        sys.stdout.write(text)
        return 0
    out = Path(args.output)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(out)
    except OSError as exc:
        if tmp.exists():
            tmp.unlink()
        print(f"grammarc: error: cannot write {out}: {exc.strerror}", file=sys.stderr)
        return 2
    return 0
