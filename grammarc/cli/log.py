"""`grammarc log --db FILE [--last N] [--format text|json]`: the episodes of a durable run."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .common import positive

__all__ = ["add_parser", "format_log", "run"]


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "log", help="show the episode log of a learning database",
        description="Print the episodes a durable run (grammarc run --db) completed, oldest "
                    "first: believed and true state, task, actions with their outcomes "
                    "(+ success, - failure), and how long each took; --format json gives "
                    "every field, the J estimates after learning included. Works while a run "
                    "is learning into the database.")
    p.add_argument("--db", required=True, metavar="FILE", help="the learning database")
    p.add_argument("--last", type=positive, metavar="N", help="only the last N episodes")
    p.add_argument("--format", choices=["text", "json"], default="text",
                   help="an aligned table (default) or a JSON list of objects")
    p.set_defaults(handler=run)



def format_log(entries: list[Any]) -> str:
    """The entries (hlsa.LogEntry) as an aligned text table."""
    heads = ["episode", "believed", "true", "task", "actions", "ok", "ms"]
    rows = []
    for e in entries:
        acts = " ".join(f"{a}{'+' if o else '-'}" for a, o in
                        zip(e.actions, e.outcomes, strict=True))
        ok = f"{sum(e.outcomes)}/{len(e.outcomes)}" + (" aborted" if e.aborted else "")
        rows.append([str(e.episode), e.believed, e.true_state or "-",
                     " ".join(e.task) or "ε", acts or "-", ok, f"{1000 * e.wall_time:.1f}"])
    right = {0, 6}
    table = [heads, *rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(heads))]
    return "\n".join("  ".join(c.rjust(w) if i in right else c.ljust(w)
                               for i, (c, w) in enumerate(zip(r, widths, strict=True))).rstrip()
                     for r in table)


def run(args: argparse.Namespace) -> int:
    """Read the log and print it."""
    from hlsa import StoreError, StoreRefusedError
    from hlsa.durable.store import Store

    try:
        with Store.read(args.db) as store:
            info, total, entries = store.info, store.episodes, store.log(args.last)
    except StoreError as exc:
        print(f"grammarc: error: {exc}", file=sys.stderr)
        return 1 if isinstance(exc, StoreRefusedError) else 2
    if args.format == "json":
        json.dump([e.to_dict() for e in entries], sys.stdout, indent=2, ensure_ascii=False)
        sys.stdout.write("\n")
        return 0
    shown = f" (the last {len(entries)})" if len(entries) < total else ""
    print(f"{args.db}: machine {info.machine.name}, command {info.command}, seed {info.seed}, "
          f"backend {info.backend}: {total} episodes{shown}")
    if entries:
        print(format_log(entries))
    return 0
