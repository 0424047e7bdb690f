"""The HGD language server (`grammarc lsp`, the `lsp` extra): pygls over standard I/O.

`analysis` knows what a document means (no pygls), `positions` converts
offsets to LSP positions, `server` answers the editor.
"""
