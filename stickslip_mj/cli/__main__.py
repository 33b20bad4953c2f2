"""``python -m stickslip_mj.cli``: the ``stickslip`` command."""

import sys

from stickslip_mj.cli import main

sys.exit(main())
