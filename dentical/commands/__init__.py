"""CLI commands: each module parses options, calls the library and renders the result."""
