"""The specification layer: syntax (AST, grammar, parser, printer) and semantics."""
