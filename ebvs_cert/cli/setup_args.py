"""The setup a command runs on: ``--config FILE.toml`` (the paper's by default) and ``--law-switch``.

Kept apart from :mod:`~ebvs_cert.cli.common` so that commands without a setup (``events``)
start without sympy.
"""

from __future__ import annotations

import argparse

from ..setup import Setup, load_setup

__all__ = ["load_cli_setup"]


def load_cli_setup(args: argparse.Namespace) -> Setup:
    """The setup of ``--config`` (the paper's by default), with ``--law-switch`` applied if given.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (``config``, optionally ``law_switch``).

    Returns
    -------
    Setup
        The setup the command runs on.
    """
    setup = load_setup(args.config)
    switch = getattr(args, "law_switch", None)
    if switch:
        setup = setup.replace(control={"switch": switch})
    return setup
