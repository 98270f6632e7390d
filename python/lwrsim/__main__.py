"""python -m lwrsim: the lwrsim command."""

import sys

from .cli import main

sys.exit(main())
