"""The ``pd-ilc`` command: one module per subcommand; parse, call the library, print."""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
