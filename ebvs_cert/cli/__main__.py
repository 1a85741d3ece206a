"""``python -m ebvs_cert.cli``: the same as the ``ebvs-cert`` command."""

import sys

from .main import main

sys.exit(main())
