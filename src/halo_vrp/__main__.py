"""``python -m halo_vrp``: the ``halo`` command line (also what ``torchrun -m halo_vrp`` runs)."""

import sys

from halo_vrp.cli import main

sys.exit(main())
