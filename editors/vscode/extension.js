// Starts `numerla lsp` (stdio) for .ssc files; everything else comes from the server.
const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const [command, ...args] = vscode.workspace.getConfiguration("numerla").get("server.command");
  client = new LanguageClient(
    "numerla",
    "numerla",
    { command, args },
    { documentSelector: [{ scheme: "file", language: "ssc" }, { scheme: "untitled", language: "ssc" }] }
  );
  context.subscriptions.push(client);
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
