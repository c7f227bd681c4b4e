"""The numerla language server on pygls, over stdio (`numerla lsp`).

Diagnostics as you type: on every open or change the front end runs at once (parse, names, types:
milliseconds) and its diagnostics are published; the full lint (front end, the Z3 analyses, noqa,
select/ignore, as `numerla lint` reports them) runs `DEBOUNCE` seconds after the last edit in a
child process. A newer edit terminates that process, so a slow solver never delays the next
answer, and a result for an old version is never published.

Hover (a name's declaration, a mode variable's range and unit comment, a let's expansion, a rule's
allowed set), go to definition and find references (`numerla_dsl.lsp.symbols`), whole-document
formatting through `numerla fmt` (the width from `[tool.numerla]`), and code actions: the fixes of
`numerla_dsl.fixes` (the `otherwise` that closes an SSC101 gap, deleting a vacuous rule, "did you
mean").

Columns: the CST counts characters (code points); LSP counts UTF-16 units by default. They agree
except after a character outside the Basic Multilingual Plane on the same line (an emoji in a
comment), which rule files hardly have.
"""

from __future__ import annotations

import asyncio
import multiprocessing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from lsprotocol import types as T
from pygls.lsp.server import LanguageServer

from numerla_dsl import cst
from numerla_dsl.config import ConfigError, Settings, load_settings
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.lint import LintOptions

DEBOUNCE = 0.3  # seconds without an edit before the analyses start
SOURCE = "numerla"


@dataclass
class _Document:
    version: int | None = None
    diagnostics: list[Diagnostic] = field(default_factory=list)  # the latest published, for code actions
    analysis: asyncio.Task[None] | None = None


class NumerlaServer(LanguageServer):
    def __init__(self) -> None:
        from importlib.metadata import PackageNotFoundError, version

        try:
            v = version("numerla")
        except PackageNotFoundError:  # pragma: no cover - a source tree
            v = "0"
        super().__init__("numerla", v, text_document_sync_kind=T.TextDocumentSyncKind.Full)
        self.documents: dict[str, _Document] = {}


def _path(uri: str) -> str:
    parsed = urlparse(uri)
    return unquote(parsed.path) if parsed.scheme == "file" else uri


def _settings(uri: str) -> Settings:
    path = Path(_path(uri))
    try:
        return load_settings(start=path.parent if path.parent.is_dir() else Path.cwd())
    except ConfigError:
        return Settings()  # a broken config must not stop the editor; `numerla lint` reports it


def _range(line: int, column: int, end_line: int, end_column: int) -> T.Range:
    return T.Range(T.Position(max(0, line - 1), max(0, column - 1)), T.Position(max(0, end_line - 1), max(0, end_column - 1)))


def _span_range(s: cst.Span) -> T.Range:
    return _range(s.line, s.column, s.end_line, s.end_column)


def to_lsp(d: Diagnostic) -> T.Diagnostic:
    message = d.message + "".join(f"\n{n}" for n in d.notes)
    if d.counterexample is not None:
        mode = ", ".join(f"{k}={v}" for k, v in d.counterexample.mode.items())
        message += f"\ncounterexample: mode {mode}"
    return T.Diagnostic(
        range=_range(d.line, d.column, d.end_line, max(d.end_column, d.column + 1) if d.end_line == d.line else d.end_column),
        message=message,
        severity=T.DiagnosticSeverity.Error if d.severity == "error" else T.DiagnosticSeverity.Warning,
        code=d.code,
        source=SOURCE,
    )


def _front_end(text: str, path: str) -> list[Diagnostic]:
    from numerla_dsl.frontend import check

    return check(text, path)[1]


def _lint_in_child(conn: Any, text: str, path: str, options: LintOptions) -> None:
    from numerla_dsl.lint import lint_text_result

    try:
        conn.send([d.model_dump(mode="json") for d in lint_text_result(text, path, options).diagnostics])
    finally:
        conn.close()


# forkserver, not fork: the server has threads (pygls reads stdin in one), and a fork taken while
# another thread holds a lock (the import lock, logging's) can hang the child. The fork server is
# a clean single-threaded process that has imported the lint and the analyses once, so each child
# starts in milliseconds. Where there is no fork (Windows), spawn.
if "forkserver" in multiprocessing.get_all_start_methods():
    _CONTEXT = multiprocessing.get_context("forkserver")
    _CONTEXT.set_forkserver_preload(["numerla_dsl.lint", "numerla_dsl.analysis", "numerla_dsl.suppress"])
else:  # pragma: no cover - Windows
    _CONTEXT = multiprocessing.get_context("spawn")


async def full_lint(text: str, path: str, options: LintOptions) -> list[Diagnostic]:
    """`numerla lint`'s diagnostics for `text`, from a child process (terminated if cancelled)."""
    receive, send = _CONTEXT.Pipe(duplex=False)
    child = _CONTEXT.Process(target=_lint_in_child, args=(send, text, path, options), daemon=True)
    child.start()
    send.close()
    try:
        while not receive.poll():
            if not child.is_alive() and not receive.poll():
                return [Diagnostic(code="SSC000", severity="error", message="internal error: the analyses stopped unexpectedly", path=path)]
            await asyncio.sleep(0.02)
        return [Diagnostic.model_validate(d) for d in receive.recv()]
    finally:
        if child.is_alive():
            child.terminate()
        child.join(timeout=1)
        receive.close()


def _publish(ls: NumerlaServer, uri: str, version: int | None, diags: list[Diagnostic]) -> None:
    doc = ls.documents.setdefault(uri, _Document())
    if doc.version != version:
        return  # an answer for an older text
    doc.diagnostics = diags
    ls.text_document_publish_diagnostics(T.PublishDiagnosticsParams(uri=uri, version=version, diagnostics=[to_lsp(d) for d in diags]))


async def _analyse(ls: NumerlaServer, uri: str, version: int | None, text: str) -> None:
    await asyncio.sleep(DEBOUNCE)
    try:
        diags = await full_lint(text, _path(uri), LintOptions.from_settings(_settings(uri)))
    except asyncio.CancelledError:
        raise
    except Exception as e:  # reported to the editor's log, never lost in a task
        import traceback
        traceback.print_exc()
        ls.window_log_message(T.LogMessageParams(type=T.MessageType.Error, message=f"numerla: analyses failed: {e!r}"))
        return
    _publish(ls, uri, version, diags)


def _changed(ls: NumerlaServer, uri: str) -> None:
    document = ls.workspace.get_text_document(uri)
    doc = ls.documents.setdefault(uri, _Document())
    doc.version = document.version
    if doc.analysis is not None:
        doc.analysis.cancel()  # terminates its child process
    _publish(ls, uri, document.version, _front_end(document.source, _path(uri)))
    doc.analysis = asyncio.ensure_future(_analyse(ls, uri, document.version, document.source))


def _symbols(text: str, path: str) -> list[Any]:
    from numerla_dsl.frontend import check
    from numerla_dsl.lsp.symbols import build
    from numerla_dsl.parser import parse_module

    return build(parse_module(text, path).module, check(text, path)[0])


def _symbol_at(ls: NumerlaServer, uri: str, position: T.Position) -> tuple[Any, str] | None:
    from numerla_dsl.lsp.symbols import at

    document = ls.workspace.get_text_document(uri)
    sym = at(_symbols(document.source, _path(uri)), position.line + 1, position.character + 1)
    return (sym, document.source) if sym is not None else None


def _position(text: str, offset: int) -> T.Position:
    line = text.count("\n", 0, offset)
    return T.Position(line, offset - (text.rfind("\n", 0, offset) + 1))


def _whole(text: str) -> T.Range:
    return T.Range(T.Position(0, 0), _position(text, len(text)))


def _overlaps(d: Diagnostic, r: T.Range) -> bool:
    start, end = (d.line - 1, d.column - 1), (d.end_line - 1, d.end_column - 1)
    return not (end < (r.start.line, r.start.character) or start > (r.end.line, r.end.character))


def create_server() -> NumerlaServer:
    server = NumerlaServer()

    @server.feature(T.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: NumerlaServer, params: T.DidOpenTextDocumentParams) -> None:
        _changed(ls, params.text_document.uri)

    @server.feature(T.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: NumerlaServer, params: T.DidChangeTextDocumentParams) -> None:
        _changed(ls, params.text_document.uri)

    @server.feature(T.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: NumerlaServer, params: T.DidCloseTextDocumentParams) -> None:
        doc = ls.documents.pop(params.text_document.uri, None)
        if doc is not None and doc.analysis is not None:
            doc.analysis.cancel()
        ls.text_document_publish_diagnostics(T.PublishDiagnosticsParams(uri=params.text_document.uri, diagnostics=[]))

    @server.feature(T.TEXT_DOCUMENT_HOVER)
    def hover(ls: NumerlaServer, params: T.HoverParams) -> T.Hover | None:
        from numerla_dsl.lsp.symbols import hover_markdown

        found = _symbol_at(ls, params.text_document.uri, params.position)
        if found is None:
            return None
        return T.Hover(contents=T.MarkupContent(kind=T.MarkupKind.Markdown, value=hover_markdown(found[0])))

    @server.feature(T.TEXT_DOCUMENT_DEFINITION)
    def definition(ls: NumerlaServer, params: T.DefinitionParams) -> T.Location | None:
        found = _symbol_at(ls, params.text_document.uri, params.position)
        if found is None:
            return None
        return T.Location(uri=params.text_document.uri, range=_span_range(found[0].definition))

    @server.feature(T.TEXT_DOCUMENT_REFERENCES)
    def references(ls: NumerlaServer, params: T.ReferenceParams) -> list[T.Location] | None:
        found = _symbol_at(ls, params.text_document.uri, params.position)
        if found is None:
            return None
        sym = found[0]
        spans = ([sym.definition] if params.context.include_declaration else []) + sym.references
        return [T.Location(uri=params.text_document.uri, range=_span_range(s)) for s in spans]

    @server.feature(T.TEXT_DOCUMENT_FORMATTING)
    def formatting(ls: NumerlaServer, params: T.DocumentFormattingParams) -> list[T.TextEdit] | None:
        from numerla_dsl.formatter import FormatError, format_text

        uri = params.text_document.uri
        text = ls.workspace.get_text_document(uri).source
        try:
            out = format_text(text, _path(uri), line_width=_settings(uri).line_width)
        except FormatError as e:
            ls.window_show_message(T.ShowMessageParams(type=T.MessageType.Warning, message=f"numerla fmt: {e}"))
            return None
        return [] if out == text else [T.TextEdit(range=_whole(text), new_text=out)]

    @server.feature(T.TEXT_DOCUMENT_CODE_ACTION, T.CodeActionOptions(code_action_kinds=[T.CodeActionKind.QuickFix]))
    def code_action(ls: NumerlaServer, params: T.CodeActionParams) -> list[T.CodeAction] | None:
        from numerla_dsl.fixes import fixes_for

        uri = params.text_document.uri
        text = ls.workspace.get_text_document(uri).source
        doc = ls.documents.get(uri)
        if doc is None:
            return None
        actions = []
        for d, fix in fixes_for(text, doc.diagnostics, _path(uri)):
            if not _overlaps(d, params.range):
                continue
            edits = [T.TextEdit(range=T.Range(_position(text, e.start), _position(text, e.end)), new_text=e.new) for e in fix.edits]
            actions.append(T.CodeAction(
                title=fix.title, kind=T.CodeActionKind.QuickFix, diagnostics=[to_lsp(d)], is_preferred=fix.safe,
                edit=T.WorkspaceEdit(changes={uri: edits}),
            ))
        return actions

    return server


def main() -> None:
    create_server().start_io()
