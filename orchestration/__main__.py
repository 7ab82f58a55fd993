"""``python -m triwheel``: the ``triwheel`` command."""

import sys

from triwheel.study.cli.entry import main

sys.exit(main())
