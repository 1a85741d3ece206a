"""The setup: camera, kernels, patterns, plant, orbit, gain, design limits; the paper's preset; TOML I/O."""

from typing import TYPE_CHECKING

from ..lazy import lazy_exports
from .limits import Limits
from .parameters import SWITCHES, Camera, Control, IssEnvelope, Kernel, Orbit, Plant, Setup
from .patterns import Pattern
from .presets import PAPER_ASSUMPTIONS, paper_setup
from .toml_io import load_setup, setup_from_dict, setup_to_toml, write_setup

__all__ = ["Camera", "Control", "IssEnvelope", "Kernel", "Limits", "Orbit", "Pattern", "Plant", "Setup", "SWITCHES",
           "U", "PAPER_ASSUMPTIONS", "paper_setup", "load_setup", "setup_from_dict", "setup_to_toml",
           "write_setup"]

# U is a sympy symbol: it loads sympy on first use, not with the setup
__getattr__, __dir__ = lazy_exports(__name__, {"U": "patterns"})

if TYPE_CHECKING:  # pragma: no cover
    from .patterns import U  # noqa: F401
