"""How fast the language server re-checks a large file: in process, and over stdio.

A generated machine of 1,000 productions (the grammars of check_scaling.py).
In process: what the server does after each change (`Analysis.of(text)`: parse,
resolve, every check, and the diagnostics in LSP form), and the index of names
that the first hover, definition, references, rename or completion after a
change builds. Over stdio: a real server
(`grammarc lsp`, debounce 0) driven by pygls' client; the time from sending an
edit to receiving its diagnostics, and of a hover request.

    python benchmarks/lsp_latency.py [--productions 1000] [--repeat 30]
                                     [--out benchmarks/results/lsp_latency.json]

Goal: the in-process re-check of 1,000 productions within 50 ms.
"""

from __future__ import annotations

import argparse
import asyncio
import importlib.util
import json
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOAL_MS = 50.0


def _generate(n: int) -> str:
    spec = importlib.util.spec_from_file_location("check_scaling",
                                                  Path(__file__).with_name("check_scaling.py"))
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate(n)[0]


def _stats(seconds: list[float]) -> dict[str, float]:
    ms = sorted(s * 1000 for s in seconds)
    return {"min_ms": ms[0], "median_ms": statistics.median(ms),
            "p95_ms": ms[min(len(ms) - 1, round(0.95 * (len(ms) - 1)))], "runs": len(ms)}


def in_process(text: str, repeat: int) -> dict[str, dict[str, float]]:
    """The re-check after a change (with the LSP diagnostics), and the index of names."""
    from grammarc.lsp.analysis import Analysis
    from grammarc.lsp.positions import LineIndex
    from grammarc.lsp.server import to_lsp_diagnostic

    Analysis.of(text).index()  # warm up (the parser's tables)
    checks, indexes = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        found = Analysis.of(text, "big.hgd")
        index = LineIndex(text)
        [to_lsp_diagnostic(d, index, "file:///big.hgd") for d in found.report.diagnostics]
        t1 = time.perf_counter()
        found.index()
        t2 = time.perf_counter()
        checks.append(t1 - t0)
        indexes.append(t2 - t1)
    assert found.report.ok
    return {"in process: re-check (diagnostics)": _stats(checks),
            "in process: index of names": _stats(indexes)}


async def over_stdio(text: str, repeat: int) -> dict[str, dict[str, float]]:
    from lsprotocol import types as lsp
    from pygls.lsp.client import LanguageClient

    uri = "file:///big.hgd"
    client = LanguageClient("bench", "1")
    got: dict[int, float] = {}
    arrived = asyncio.Event()

    @client.feature(lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    def on_diagnostics(params: lsp.PublishDiagnosticsParams) -> None:
        if params.version is not None:
            got[params.version] = time.perf_counter()
            arrived.set()

    await client.start_io(sys.executable, "-m", "grammarc", "lsp")
    await client.initialize_async(lsp.InitializeParams(
        capabilities=lsp.ClientCapabilities(), initialization_options={"debounce": 0}))
    client.initialized(lsp.InitializedParams())

    async def wait(version: int) -> float:
        while version not in got:
            arrived.clear()
            await asyncio.wait_for(arrived.wait(), 30)
        return got[version]

    client.text_document_did_open(lsp.DidOpenTextDocumentParams(
        text_document=lsp.TextDocumentItem(uri=uri, language_id="hgd", version=1, text=text)))
    await wait(1)
    line = text.count("\n", 0, text.index("N10 ->"))
    edits, hovers = [], []
    for k in range(repeat):
        version = k + 2
        t0 = time.perf_counter()
        client.text_document_did_change(lsp.DidChangeTextDocumentParams(
            text_document=lsp.VersionedTextDocumentIdentifier(uri=uri, version=version),
            content_changes=[lsp.TextDocumentContentChangePartial(
                range=lsp.Range(start=lsp.Position(line=line, character=0),
                                end=lsp.Position(line=line, character=0)),
                text=" " if k % 2 == 0 else "")]))
        edits.append(await wait(version) - t0)
        t0 = time.perf_counter()
        await client.text_document_hover_async(lsp.HoverParams(
            text_document=lsp.TextDocumentIdentifier(uri=uri),
            position=lsp.Position(line=line, character=3)))
        hovers.append(time.perf_counter() - t0)
    await client.shutdown_async(None)
    client.exit(None)
    await client.stop()
    return {"edit_to_diagnostics": _stats(edits), "hover": _stats(hovers)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--productions", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=30)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" /
                                             "lsp_latency.json"))
    args = parser.parse_args()
    text = _generate(args.productions)
    rows = in_process(text, args.repeat)
    rows.update({f"over stdio: {k.replace('_', ' ')}": v
                 for k, v in asyncio.run(over_stdio(text, args.repeat)).items()})
    print(f"language server latency, {args.productions:,} productions "
          f"({len(text.splitlines()):,} lines), {args.repeat} runs each")
    print(f"{'measure':<40} {'min ms':>8} {'median ms':>10} {'p95 ms':>8}")
    for name, r in rows.items():
        print(f"{name:<40} {r['min_ms']:>8.1f} {r['median_ms']:>10.1f} {r['p95_ms']:>8.1f}")
    inproc = rows["in process: re-check (diagnostics)"]["median_ms"]
    verdict = "met" if inproc <= GOAL_MS else "MISSED"
    print(f"goal: in-process re-check within {GOAL_MS:.0f} ms: {verdict} ({inproc:.1f} ms)")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"productions": args.productions, "repeat": args.repeat,
                               "python": platform.python_version(),
                               "machine": platform.machine(), "goal_ms": GOAL_MS,
                               "results": rows}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
