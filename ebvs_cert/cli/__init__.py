"""The ``ebvs-cert`` command line: a thin layer over the library."""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
