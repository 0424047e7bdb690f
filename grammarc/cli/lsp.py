"""`grammarc lsp`: the HGD language server, over standard input and output."""

from __future__ import annotations

import argparse
import sys
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser("lsp", help="run the HGD language server (for editors)",
                       description="Run the HGD language server on standard input and output "
                                   "(the Language Server Protocol): diagnostics as you type, "
                                   "hover, go to definition, references, completion, outline, "
                                   "formatting and rename. Needs the lsp extra "
                                   "(pip install 'grammarc[lsp]').")
    p.add_argument("--stdio", action="store_true",
                   help="use standard input and output (the default and only transport)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Serve until the editor says exit (1 without a `shutdown` request before) or goes away."""
    try:
        from ..lsp.server import main
    except ImportError as exc:
        print(f"grammarc: error: the language server needs the lsp extra ({exc.name} is not "
              "installed): pip install 'grammarc[lsp]'", file=sys.stderr)
        return 2
    return main()
