// Starts `tbtc lsp` (the command in the setting tbt.server.command) for .tbt files.
"use strict";
const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const [command, ...args] = vscode.workspace.getConfiguration("tbt").get("server.command");
  client = new LanguageClient(
    "tbt",
    "tbtc language server",
    { command, args },
    { documentSelector: [{ scheme: "file", language: "tbt" }] },
  );
  context.subscriptions.push(client);
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
