"""`numerla lsp`: the language server for rule files (pygls, over stdio).

* `symbols`: what a name means at a position: its definition, its references, what hover shows
  (built from the CST, with the IR for a let's expansion and a rule's allowed set);
* `server`: the pygls server: diagnostics as you type (the front end at once; the Z3 analyses
  debounced, in a child process that a newer edit terminates), hover, definition, references,
  formatting through `numerla fmt`, and code actions (the fixes of `numerla_dsl.fixes`).

pygls and lsprotocol come with the [lsp] extra; only `server` imports them.
"""
