"""The ``ebvs-cert`` command line: a thin layer over the library, one module per command group.

:mod:`~ebvs_cert.cli.main` holds the parser and the exit codes; a command's module is
imported when the command runs.
"""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
