"""The setup: camera, kernels, patterns, plant, orbit, gain, design limits; the paper's preset; TOML I/O."""

from .limits import Limits
from .parameters import SWITCHES, Camera, Control, IssEnvelope, Kernel, Orbit, Plant, Setup
from .patterns import Pattern, U
from .presets import PAPER_ASSUMPTIONS, paper_setup
from .toml_io import load_setup, setup_from_dict, setup_to_toml, write_setup

__all__ = ["Camera", "Control", "IssEnvelope", "Kernel", "Limits", "Orbit", "Pattern", "Plant", "Setup", "SWITCHES",
           "U", "PAPER_ASSUMPTIONS", "paper_setup", "load_setup", "setup_from_dict", "setup_to_toml",
           "write_setup"]
