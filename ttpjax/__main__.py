"""``python -m ttpjax``: the ttpjax command line."""

import sys

from .cli import main

sys.exit(main())
