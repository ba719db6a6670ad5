"""``python -m pd_ilc.cli``: the same as the ``pd-ilc`` command."""

import sys

from .main import main

sys.exit(main())
