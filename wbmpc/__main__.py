"""``python -m wbmpc``: the command-line tool (:mod:`wbmpc.cli`)."""

import sys

from wbmpc.cli.main import main

sys.exit(main())
