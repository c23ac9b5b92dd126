"""``python -m shimmy_fmu.cli``: the same as the ``shimmy-fmu`` command."""

import sys

from . import main

sys.exit(main())
