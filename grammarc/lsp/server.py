"""The language server: pygls wiring of `grammarc.lsp.analysis`.

Diagnostics are published when a document opens and, debounced, after it
changes (`initializationOptions.debounce`, seconds, default 0.15); every
other answer comes from the document's current analysis, computed once per
version. Rename refuses, with a message, what would change the machine's
meaning.
"""

from __future__ import annotations

import asyncio
import sys
from typing import BinaryIO

from lsprotocol import types as lsp
from pygls.exceptions import JsonRpcInvalidParams
from pygls.lsp.server import LanguageServer
from pygls.uris import to_fs_path

from .. import __version__
from ..diagnostics import Diagnostic, Severity
from ..formatter import format_source
from ..source import Source
from .analysis import Analysis, Outline, RenameError
from .positions import LineIndex

__all__ = ["DEFAULT_DEBOUNCE", "HgdServer", "build_server", "main", "serve"]

#: Seconds to wait after a change before checking again (more changes restart the wait).
DEFAULT_DEBOUNCE = 0.15

_SEVERITY = {Severity.ERROR: lsp.DiagnosticSeverity.Error,
             Severity.WARNING: lsp.DiagnosticSeverity.Warning,
             Severity.NOTE: lsp.DiagnosticSeverity.Information}
_SYMBOL_KIND = {"machine": lsp.SymbolKind.Module, "settings": lsp.SymbolKind.Namespace,
                "setting": lsp.SymbolKind.Property, "states": lsp.SymbolKind.Enum,
                "state": lsp.SymbolKind.EnumMember, "primitive": lsp.SymbolKind.Class,
                "action": lsp.SymbolKind.Method, "command": lsp.SymbolKind.Module,
                "nonterminal": lsp.SymbolKind.Variable}
_COMPLETION_KIND = {"primitive": lsp.CompletionItemKind.Class,
                    "nonterminal": lsp.CompletionItemKind.Variable,
                    "state": lsp.CompletionItemKind.EnumMember,
                    "setting": lsp.CompletionItemKind.Property,
                    "action": lsp.CompletionItemKind.Method,
                    "keyword": lsp.CompletionItemKind.Keyword}


class HgdServer(LanguageServer):
    """A pygls server that keeps one analysis per open document."""

    def __init__(self) -> None:
        super().__init__("grammarc", __version__,
                         text_document_sync_kind=lsp.TextDocumentSyncKind.Incremental)
        self.debounce = DEFAULT_DEBOUNCE
        self.analyses: dict[str, tuple[int | None, str, Analysis, LineIndex]] = {}
        self.pending: dict[str, asyncio.Task[None]] = {}
        #: Whether the client asked to shut down, and to exit (`exit` without `shutdown`
        #: ends with status 1; an editor that goes away without either, with 0).
        self.shut_down = False
        self.exit_asked = False

    def analysis(self, uri: str) -> tuple[Analysis, LineIndex]:
        """The analysis of the document's current text (computed once per version)."""
        doc = self.workspace.get_text_document(uri)
        text = doc.source
        cached = self.analyses.get(uri)
        if cached is not None and cached[0] == doc.version and cached[1] == text:
            return cached[2], cached[3]
        name = to_fs_path(uri) or uri
        found = Analysis.of(text, name)
        index = LineIndex(text)
        self.analyses[uri] = (doc.version, text, found, index)
        return found, index

    def publish(self, uri: str) -> None:
        """Check the document and send its diagnostics."""
        found, index = self.analysis(uri)
        doc = self.workspace.get_text_document(uri)
        diagnostics = [to_lsp_diagnostic(d, index, uri) for d in found.report.diagnostics]
        self.text_document_publish_diagnostics(
            lsp.PublishDiagnosticsParams(uri=uri, diagnostics=diagnostics, version=doc.version))

    def schedule(self, uri: str, delay: float) -> None:
        """Publish after `delay` seconds, unless another change comes first."""
        task = self.pending.pop(uri, None)
        if task is not None:
            task.cancel()

        async def later() -> None:
            await asyncio.sleep(delay)
            self.pending.pop(uri, None)
            self.publish(uri)

        self.pending[uri] = asyncio.ensure_future(later())


def _range(index: LineIndex, start: int, end: int) -> lsp.Range:
    a, b = index.position(start), index.position(end)
    return lsp.Range(start=lsp.Position(line=a[0], character=a[1]),
                     end=lsp.Position(line=b[0], character=b[1]))


def to_lsp_diagnostic(d: Diagnostic, index: LineIndex, uri: str) -> lsp.Diagnostic:
    """A grammarc diagnostic as an LSP one (the hint after the message, related places as
    related information)."""
    message = d.message + (f"\nhint: {d.hint}" if d.hint else "")
    related = [lsp.DiagnosticRelatedInformation(
        location=lsp.Location(uri=uri, range=_range(index, r.span.start, r.span.end)),
        message=r.message) for r in d.related]
    return lsp.Diagnostic(range=_range(index, d.span.start, d.span.end), message=message,
                          severity=_SEVERITY[d.severity], code=d.code, source="grammarc",
                          related_information=related or None)


def _outline(o: Outline, index: LineIndex) -> lsp.DocumentSymbol:
    return lsp.DocumentSymbol(name=o.name, kind=_SYMBOL_KIND[o.kind],
                              range=_range(index, *o.extent),
                              selection_range=_range(index, *o.selection),
                              detail=o.detail or None,
                              children=[_outline(c, index) for c in o.children])


def build_server() -> HgdServer:
    """A server with every feature registered."""
    server = HgdServer()

    @server.feature(lsp.INITIALIZE)
    def initialize(ls: HgdServer, params: lsp.InitializeParams) -> None:
        options = params.initialization_options
        if isinstance(options, dict) and isinstance(options.get("debounce"), int | float):
            ls.debounce = max(0.0, float(options["debounce"]))

    @server.feature(lsp.SHUTDOWN)
    def shutdown(ls: HgdServer, params: None) -> None:
        ls.shut_down = True

    @server.feature(lsp.EXIT)
    def exit_(ls: HgdServer, params: None) -> None:
        ls.exit_asked = True

    @server.feature(lsp.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: HgdServer, params: lsp.DidOpenTextDocumentParams) -> None:
        ls.publish(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: HgdServer, params: lsp.DidChangeTextDocumentParams) -> None:
        ls.schedule(params.text_document.uri, ls.debounce)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: HgdServer, params: lsp.DidCloseTextDocumentParams) -> None:
        uri = params.text_document.uri
        task = ls.pending.pop(uri, None)
        if task is not None:
            task.cancel()
        ls.analyses.pop(uri, None)
        ls.text_document_publish_diagnostics(lsp.PublishDiagnosticsParams(uri=uri,
                                                                          diagnostics=[]))

    @server.feature(lsp.TEXT_DOCUMENT_HOVER)
    def hover(ls: HgdServer, params: lsp.HoverParams) -> lsp.Hover | None:
        found, index = ls.analysis(params.text_document.uri)
        at = index.offset(params.position.line, params.position.character)
        shown = found.hover(at)
        if shown is None:
            return None
        text, (start, end) = shown
        return lsp.Hover(contents=lsp.MarkupContent(kind=lsp.MarkupKind.Markdown, value=text),
                         range=_range(index, start, end))

    @server.feature(lsp.TEXT_DOCUMENT_DEFINITION)
    def definition(ls: HgdServer, params: lsp.DefinitionParams) -> lsp.Location | None:
        uri = params.text_document.uri
        found, index = ls.analysis(uri)
        sym = found.symbol_at(index.offset(params.position.line, params.position.character))
        if sym is None or sym.decl is None:
            return None
        return lsp.Location(uri=uri, range=_range(index, *sym.decl))

    @server.feature(lsp.TEXT_DOCUMENT_REFERENCES)
    def references(ls: HgdServer, params: lsp.ReferenceParams) -> list[lsp.Location]:
        uri = params.text_document.uri
        found, index = ls.analysis(uri)
        sym = found.symbol_at(index.offset(params.position.line, params.position.character))
        if sym is None:
            return []
        refs = sym.refs
        if not params.context.include_declaration and sym.decl is not None:
            refs = [r for r in refs if r != sym.decl]
        return [lsp.Location(uri=uri, range=_range(index, *r)) for r in refs]

    @server.feature(lsp.TEXT_DOCUMENT_COMPLETION,
                    lsp.CompletionOptions(trigger_characters=["[", ",", " "]))
    def completion(ls: HgdServer, params: lsp.CompletionParams) -> lsp.CompletionList:
        found, index = ls.analysis(params.text_document.uri)
        at = index.offset(params.position.line, params.position.character)
        items = [lsp.CompletionItem(label=c.label, kind=_COMPLETION_KIND.get(c.kind),
                                    detail=c.detail or None) for c in found.completions(at)]
        return lsp.CompletionList(is_incomplete=False, items=items)

    @server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    def document_symbol(ls: HgdServer,
                        params: lsp.DocumentSymbolParams) -> list[lsp.DocumentSymbol]:
        found, index = ls.analysis(params.text_document.uri)
        return [_outline(o, index) for o in found.outline()]

    @server.feature(lsp.TEXT_DOCUMENT_FORMATTING)
    def formatting(ls: HgdServer, params: lsp.DocumentFormattingParams) -> list[lsp.TextEdit]:
        uri = params.text_document.uri
        doc = ls.workspace.get_text_document(uri)
        text = doc.source
        result = format_source(Source(to_fs_path(uri) or uri, text))
        if result.text is None or not result.changed:
            return []
        index = LineIndex(text)
        return [lsp.TextEdit(range=_range(index, 0, len(text)), new_text=result.text)]

    @server.feature(lsp.TEXT_DOCUMENT_PREPARE_RENAME)
    def prepare_rename(ls: HgdServer, params: lsp.PrepareRenameParams) -> lsp.Range | None:
        found, index = ls.analysis(params.text_document.uri)
        at = index.offset(params.position.line, params.position.character)
        sym, where = found.symbol_at(at), found.occurrence_at(at)
        if sym is None or where is None:
            return None
        try:
            found.rename(at, sym.name)
        except RenameError as exc:
            raise JsonRpcInvalidParams(str(exc)) from None
        return _range(index, *where)

    @server.feature(lsp.TEXT_DOCUMENT_RENAME)
    def rename(ls: HgdServer, params: lsp.RenameParams) -> lsp.WorkspaceEdit:
        uri = params.text_document.uri
        found, index = ls.analysis(uri)
        at = index.offset(params.position.line, params.position.character)
        try:
            spans = found.rename(at, params.new_name)
        except RenameError as exc:
            raise JsonRpcInvalidParams(str(exc)) from None
        edits = [lsp.TextEdit(range=_range(index, *s), new_text=params.new_name) for s in spans]
        return lsp.WorkspaceEdit(changes={uri: edits})

    return server


class _KeptOpen:
    """The output stream handed to pygls: its `close()` at `exit` only flushes, so that
    standard output stays open for the interpreter's own final flush."""

    def __init__(self, stream: BinaryIO) -> None:
        self._stream = stream

    def write(self, data: bytes) -> int:
        return self._stream.write(data)

    def flush(self) -> None:
        self._stream.flush()

    def close(self) -> None:
        self._stream.flush()


def serve(stdin: BinaryIO, stdout: BinaryIO) -> int:
    """Serve on `stdin` and `stdout` until the client exits or the input ends; the exit
    status: as the protocol asks, 1 for an `exit` without a `shutdown` request before it,
    otherwise 0 (also when the input ends: the editor went away)."""
    server = build_server()
    # pygls ends its loop on `exit` with SystemExit and keeps the status to itself.
    server.start_io(stdin, _KeptOpen(stdout))  # type: ignore[arg-type]
    return 1 if server.exit_asked and not server.shut_down else 0


def main() -> int:
    """Serve on standard input and output until the client exits; the exit status."""
    return serve(sys.stdin.buffer, sys.stdout.buffer)
