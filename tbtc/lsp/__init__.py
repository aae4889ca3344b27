"""The language server (``tbtc lsp``): :mod:`~tbtc.lsp.index` and :mod:`~tbtc.lsp.analysis`
know a document and its imports, :mod:`~tbtc.lsp.features` answers an editor's questions,
and :mod:`~tbtc.lsp.server` (the only module that imports pygls, an optional dependency:
``pip install 'tbtc[lsp]'``) speaks the protocol."""
