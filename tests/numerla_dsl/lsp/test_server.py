"""`numerla lsp` over stdio, driven by a real LSP client (pytest-lsp): never by calling handlers.

One server process for the module (starting it costs an interpreter); each test opens its own
document. Diagnostics arrive twice per edit: the front end's at once, then the full lint's.
"""

from __future__ import annotations

import asyncio
import os
import sys
from pathlib import Path

import pytest

pytest_lsp = pytest.importorskip("pytest_lsp")
from lsprotocol import types as T  # noqa: E402
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = (ROOT / "rules" / "example.ssc").read_text()
GAP = """ruleset g
mode {
  x : real [0, 10]   # metres
  light : {red, green}
}
action a : {1, 0, -1}
let half = x / 2
let quarter = half / 2

rule low "the lower half":
  when quarter < 1 and light == red
  allow a == 1
rule never:
  when x > 20
  allow *

fallback a = -1
"""
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest_lsp.fixture(
    scope="module",
    config=ClientServerConfig(server_command=[sys.executable, "-m", "runtime.applications.cli", "lsp"], server_env=ENV),
)
async def client(lsp_client: LanguageClient):
    await lsp_client.initialize_session(
        T.InitializeParams(capabilities=client_capabilities("visual-studio-code"), root_uri=ROOT.as_uri())
    )
    yield
    await lsp_client.shutdown_session()


def _uri(name: str) -> str:
    return (ROOT / "tests" / name).as_uri()  # never written: the text lives in the editor


async def _open(client: LanguageClient, name: str, text: str) -> str:
    uri = _uri(name)
    client.text_document_did_open(T.DidOpenTextDocumentParams(text_document=T.TextDocumentItem(uri=uri, language_id="ssc", version=1, text=text)))
    return uri


async def _ask(request, timeout: float = 30.0):
    return await asyncio.wait_for(request, timeout)


async def _until(client: LanguageClient, uri: str, pred, timeout: float = 60.0) -> list[T.Diagnostic]:
    """Wait until the diagnostics published for `uri` satisfy `pred`."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while loop.time() < end:
        diags = client.diagnostics.get(uri)
        if diags is not None and pred(diags):
            return list(diags)
        await asyncio.sleep(0.05)
    raise AssertionError(f"no such diagnostics for {uri}; last: {client.diagnostics.get(uri)}")


def _codes(diags) -> set[str]:
    return {d.code for d in diags}


@pytest.mark.asyncio(loop_scope="module")
async def test_front_end_at_once_then_the_analyses(client: LanguageClient) -> None:
    uri = await _open(client, "gap.ssc", GAP)
    diags = await _until(client, uri, lambda d: {"SSC101", "SSC103"} <= _codes(d))
    never = next(d for d in diags if d.code == "SSC103")
    assert never.range.start == T.Position(12, 0) and never.severity == T.DiagnosticSeverity.Warning
    # a typo: the front end reports it (the analyses do not run on a file with errors)
    client.text_document_did_change(T.DidChangeTextDocumentParams(
        text_document=T.VersionedTextDocumentIdentifier(uri=uri, version=2),
        content_changes=[T.TextDocumentContentChangeWholeDocument(text=GAP.replace("when quarter < 1", "when quartr < 1"))],
    ))
    diags = await _until(client, uri, lambda d: "SSC002" in _codes(d))
    assert _codes(diags) == {"SSC002"}
    typo = diags[0]
    assert (typo.range.start.line, typo.range.start.character) == (10, 7)
    assert "did you mean `quarter`?" in typo.message


@pytest.mark.asyncio(loop_scope="module")
async def test_a_newer_edit_wins_over_a_running_analysis(client: LanguageClient) -> None:
    uri = await _open(client, "race.ssc", GAP)
    for version in range(2, 8):  # edits faster than the debounce: only the last one is analysed
        text = GAP if version < 7 else GAP.replace("rule never:\n  when x > 20\n  allow *\n", "")
        client.text_document_did_change(T.DidChangeTextDocumentParams(
            text_document=T.VersionedTextDocumentIdentifier(uri=uri, version=version),
            content_changes=[T.TextDocumentContentChangeWholeDocument(text=text)]))
    diags = await _until(client, uri, lambda d: "SSC101" in _codes(d))
    assert "SSC103" not in _codes(diags)
    await asyncio.sleep(1.0)  # nothing older is published after it
    assert "SSC103" not in _codes(client.diagnostics[uri])


@pytest.mark.asyncio(loop_scope="module")
async def test_hover_shows_declaration_unit_expansion_and_allowed_set(client: LanguageClient) -> None:
    uri = await _open(client, "hover.ssc", GAP)

    async def hover(line: int, character: int) -> str:
        h = await _ask(client.text_document_hover_async(T.HoverParams(text_document=T.TextDocumentIdentifier(uri), position=T.Position(line, character))))
        assert h is not None
        return h.contents.value

    x = await hover(10, 24)  # `light` in the rule (0-based line 10)
    assert "light : {red, green}" in x and "mode variable" in x
    assert "metres" in await hover(2, 2)  # x's unit comment
    q = await hover(10, 9)  # `quarter`
    assert "let quarter = half / 2" in q and "expands to `0.25 * x`" in q
    rule = await hover(9, 6)  # `low`
    assert "a in {1}" in rule and "when quarter < 1 and light == red" in rule
    member = await hover(10, 35)  # `red`
    assert "a member of light : {red, green}" in member


@pytest.mark.asyncio(loop_scope="module")
async def test_definition_and_references(client: LanguageClient) -> None:
    uri = await _open(client, "refs.ssc", GAP)
    loc = await _ask(client.text_document_definition_async(T.DefinitionParams(text_document=T.TextDocumentIdentifier(uri), position=T.Position(10, 9))))
    assert isinstance(loc, T.Location) and loc.range.start == T.Position(7, 4)  # `let quarter`
    refs = await _ask(client.text_document_references_async(T.ReferenceParams(
        text_document=T.TextDocumentIdentifier(uri), position=T.Position(2, 2), context=T.ReferenceContext(include_declaration=True))))
    assert sorted((r.range.start.line, r.range.start.character) for r in refs) == [(2, 2), (6, 11), (13, 7)]
    members = await _ask(client.text_document_references_async(T.ReferenceParams(
        text_document=T.TextDocumentIdentifier(uri), position=T.Position(3, 12), context=T.ReferenceContext(include_declaration=False))))
    assert [(r.range.start.line, r.range.start.character) for r in members] == [(10, 32)]


@pytest.mark.asyncio(loop_scope="module")
async def test_formatting_goes_through_fmt(client: LanguageClient) -> None:
    messy = EXAMPLE.replace("param target_speed", "param   target_speed")
    uri = await _open(client, "fmt.ssc", messy)
    edits = await _ask(client.text_document_formatting_async(T.DocumentFormattingParams(
        text_document=T.TextDocumentIdentifier(uri), options=T.FormattingOptions(tab_size=2, insert_spaces=True))))
    assert len(edits) == 1 and edits[0].new_text == EXAMPLE


@pytest.mark.asyncio(loop_scope="module")
async def test_code_actions_close_the_gap_and_correct_a_typo(client: LanguageClient) -> None:
    uri = await _open(client, "actions.ssc", GAP)
    await _until(client, uri, lambda d: "SSC101" in _codes(d))
    whole = T.Range(T.Position(0, 0), T.Position(17, 0))
    actions = await _ask(client.text_document_code_action_async(T.CodeActionParams(
        text_document=T.TextDocumentIdentifier(uri), range=whole, context=T.CodeActionContext(diagnostics=[]))))
    titles = [a.title for a in actions]
    assert any(t.startswith("add `otherwise allow a == -1`") for t in titles)
    gap = next(a for a in actions if a.title.startswith("add `otherwise"))
    [edit] = gap.edit.changes[uri]
    assert "otherwise allow a == -1" in edit.new_text and edit.range.start == edit.range.end
    typo_text = GAP.replace("light == red", "light == rde")
    client.text_document_did_change(T.DidChangeTextDocumentParams(
        text_document=T.VersionedTextDocumentIdentifier(uri=uri, version=2),
        content_changes=[T.TextDocumentContentChangeWholeDocument(text=typo_text)]))
    await _until(client, uri, lambda d: "SSC006" in _codes(d))
    actions = await _ask(client.text_document_code_action_async(T.CodeActionParams(
        text_document=T.TextDocumentIdentifier(uri), range=whole, context=T.CodeActionContext(diagnostics=[]))))
    fix = next(a for a in actions if "`red`" in a.title)
    [edit] = fix.edit.changes[uri]
    assert edit.new_text == "red" and (edit.range.start.line, edit.range.start.character) == (10, 32)
