"""The language server, driven over stdio by pygls' own LSP client (`grammarc lsp`)."""

from __future__ import annotations

import asyncio
import sys
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("pygls")

from lsprotocol import types as lsp
from pygls.exceptions import JsonRpcException
from pygls.lsp.client import LanguageClient

ROOT = Path(__file__).resolve().parents[2]
GRAB = (ROOT / "specs" / "grab_strut.hgd").read_text("utf-8")
URI = "file:///machines/cell.hgd"
TIMEOUT = 20.0


class Session:
    """A running server and a client that records published diagnostics."""

    def __init__(self, client: LanguageClient) -> None:
        self.client = client
        self.published: list[lsp.PublishDiagnosticsParams] = []
        self.arrived = asyncio.Event()

    async def diagnostics(self, version: int) -> list[lsp.Diagnostic]:
        """The diagnostics published for a version of the document (waits for them)."""
        async def wait() -> list[lsp.Diagnostic]:
            while True:
                for p in self.published:
                    if p.uri == URI and p.version == version:
                        return p.diagnostics
                self.arrived.clear()
                await self.arrived.wait()
        return await asyncio.wait_for(wait(), TIMEOUT)

    def open(self, text: str, version: int = 1) -> None:
        self.client.text_document_did_open(lsp.DidOpenTextDocumentParams(
            text_document=lsp.TextDocumentItem(uri=URI, language_id="hgd", version=version,
                                               text=text)))

    def change(self, version: int, start: tuple[int, int], end: tuple[int, int],
               text: str) -> None:
        rng = lsp.Range(start=lsp.Position(line=start[0], character=start[1]),
                        end=lsp.Position(line=end[0], character=end[1]))
        self.client.text_document_did_change(lsp.DidChangeTextDocumentParams(
            text_document=lsp.VersionedTextDocumentIdentifier(uri=URI, version=version),
            content_changes=[lsp.TextDocumentContentChangePartial(range=rng, text=text)]))


def run_session(body: Callable[[Session], Awaitable[None]], debounce: float = 0.05) -> None:
    async def main() -> None:
        client = LanguageClient("grammarc-tests", "1")
        session = Session(client)

        @client.feature(lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
        def on_diagnostics(params: lsp.PublishDiagnosticsParams) -> None:
            session.published.append(params)
            session.arrived.set()

        await client.start_io(sys.executable, "-m", "grammarc", "lsp", "--stdio")
        try:
            result = await asyncio.wait_for(client.initialize_async(lsp.InitializeParams(
                capabilities=lsp.ClientCapabilities(), process_id=None, root_uri=None,
                initialization_options={"debounce": debounce})), TIMEOUT)
            assert result.server_info is not None and result.server_info.name == "grammarc"
            client.initialized(lsp.InitializedParams())
            await body(session)
        finally:  # a clean exit, even after a failed assertion
            try:
                await asyncio.wait_for(client.shutdown_async(None), TIMEOUT)
                client.exit(None)
            finally:
                await asyncio.wait_for(client.stop(), TIMEOUT)

    asyncio.run(main())


def pos(text: str, needle: str, delta: int = 0) -> lsp.Position:
    offset = text.index(needle) + delta
    line = text.count("\n", 0, offset)
    return lsp.Position(line=line, character=offset - (text.rfind("\n", 0, offset) + 1))


def doc() -> lsp.TextDocumentIdentifier:
    return lsp.TextDocumentIdentifier(uri=URI)


def test_diagnostics_on_open_and_on_change() -> None:
    bad = "primitive e1 { action a1 cost 0.1 }\ncommand go {\n    S -> e1 | e2\n}\n"

    async def body(s: Session) -> None:
        s.open(bad)
        (d,) = await s.diagnostics(1)
        assert d.code == "E102" and d.severity == lsp.DiagnosticSeverity.Error
        assert d.range.start == lsp.Position(line=2, character=14)
        assert d.range.end == lsp.Position(line=2, character=16)
        assert "hint: did you mean `e1`?" in d.message and d.source == "grammarc"
        s.change(2, (2, 14), (2, 16), "e1")  # fix the typo: now W601 (e1 written twice)
        (d,) = await s.diagnostics(2)
        assert d.code == "W601" and d.range.start == lsp.Position(line=2, character=9)
        (rel,) = d.related_information or []
        assert rel.location.uri == URI and rel.location.range.start.character == 14
        assert rel.message == "derivation 2, step 1: here the derivations part"
        # several quick changes: the debounce publishes only for the last
        s.change(3, (2, 14), (2, 16), "e3")
        s.change(4, (2, 14), (2, 16), "e1 e1")
        assert [x.code for x in await s.diagnostics(4)] == []
        assert not [p for p in s.published if p.version == 3]

    run_session(body, debounce=0.3)


def test_hover_definition_references() -> None:
    async def body(s: Session) -> None:
        c = s.client
        s.open(GRAB)
        await s.diagnostics(1)
        hover = await c.text_document_hover_async(lsp.HoverParams(
            text_document=doc(), position=pos(GRAB, "a32", 1)))
        assert hover is not None and isinstance(hover.contents, lsp.MarkupContent)
        assert "**action** `a32` of primitive task `e3`" in hover.contents.value
        assert "| lights_on | 0.5 | 0.5 | 0 | 0.85 |" in hover.contents.value
        hover = await c.text_document_hover_async(lsp.HoverParams(
            text_document=doc(), position=pos(GRAB, "e3 A [0.5]")))
        assert hover is not None and "**primitive task** `e3` — locate object" in (
            hover.contents.value)  # type: ignore[union-attr]
        hover = await c.text_document_hover_async(lsp.HoverParams(
            text_document=doc(), position=pos(GRAB, "B -> e2")))
        assert hover is not None and "conflicting subset of 2 productions" in (
            hover.contents.value)  # type: ignore[union-attr]
        hover = await c.text_document_hover_async(lsp.HoverParams(
            text_document=doc(), position=pos(GRAB, "[1.0]", 1)))
        assert hover is not None and "**production** `A -> e4 e1 B`" in (
            hover.contents.value)  # type: ignore[union-attr]
        found = await c.text_document_definition_async(lsp.DefinitionParams(
            text_document=doc(), position=pos(GRAB, "e1 B")))
        assert isinstance(found, lsp.Location)
        assert found.range.start == pos(GRAB, 'e1 "move')
        refs = await c.text_document_references_async(lsp.ReferenceParams(
            text_document=doc(), position=pos(GRAB, "B [1.0]"),
            context=lsp.ReferenceContext(include_declaration=True)))
        assert refs is not None
        assert sorted((r.range.start.line, r.range.start.character) for r in refs) == sorted(
            (p.line, p.character) for p in (pos(GRAB, "B [1.0]"), pos(GRAB, "B -> e2")))
        assert len(refs) == 2
        refs = await c.text_document_references_async(lsp.ReferenceParams(
            text_document=doc(), position=pos(GRAB, "B [1.0]"),
            context=lsp.ReferenceContext(include_declaration=False)))
        assert [r.range.start for r in refs or []] == [pos(GRAB, "B [1.0]")]

    run_session(body)


def test_completion_symbols_formatting_rename() -> None:
    text = ("states on, off\nprimitive e1 \"move\" { action a1 cost 0.1 prior [on=0.5, off=0.5] }\n"
            "command go {S->e1 A A->e1}\n")

    async def body(s: Session) -> None:
        c = s.client
        s.open(text)
        await s.diagnostics(1)

        async def labels(position: lsp.Position) -> dict[str, Any]:
            result = await c.text_document_completion_async(lsp.CompletionParams(
                text_document=doc(), position=position))
            items = result.items if isinstance(result, lsp.CompletionList) else result or []
            return {i.label: i.kind for i in items}

        got = await labels(pos(text, "A A->", 1))  # after `S->e1 A`
        assert got["e1"] == lsp.CompletionItemKind.Class
        assert got["A"] == got["S"] == lsp.CompletionItemKind.Variable
        got = await labels(pos(text, "off=0.5"))  # inside brackets: states
        assert set(got) == {"on", "off"}
        got = await labels(lsp.Position(line=0, character=0))
        assert "primitive" in got and "command" in got

        symbols = await c.text_document_document_symbol_async(lsp.DocumentSymbolParams(
            text_document=doc()))
        tree = {sym.name: [k.name for k in sym.children or []]
                for sym in symbols or [] if isinstance(sym, lsp.DocumentSymbol)}
        assert tree == {"states": ["on", "off"], "e1": ["a1"], "go": ["S", "A"]}

        edits = await c.text_document_formatting_async(lsp.DocumentFormattingParams(
            text_document=doc(), options=lsp.FormattingOptions(tab_size=4,
                                                                insert_spaces=True)))
        assert edits is not None and len(edits) == 1
        assert "command go {\n    S -> e1 A\n    A -> e1\n}\n" in edits[0].new_text

        prepared = await c.text_document_prepare_rename_async(lsp.PrepareRenameParams(
            text_document=doc(), position=pos(text, "A->")))
        assert prepared is not None
        edit = await c.text_document_rename_async(lsp.RenameParams(
            text_document=doc(), position=pos(text, "A->"), new_name="Grasp"))
        assert edit is not None and edit.changes is not None
        changes = edit.changes[URI]
        assert len(changes) == 2 and all(e.new_text == "Grasp" for e in changes)
        edit = await c.text_document_rename_async(lsp.RenameParams(
            text_document=doc(), position=pos(text, "off\n"), new_name="dark"))
        assert edit is not None and len(edit.changes[URI]) == 2  # type: ignore[index]
        with pytest.raises(JsonRpcException, match="already a primitive"):
            await c.text_document_rename_async(lsp.RenameParams(
                text_document=doc(), position=pos(text, "A->"), new_name="e1"))
        with pytest.raises(JsonRpcException, match="only primitive tasks, nonterminals"):
            await c.text_document_rename_async(lsp.RenameParams(
                text_document=doc(), position=pos(text, "a1"), new_name="b1"))

    run_session(body)
