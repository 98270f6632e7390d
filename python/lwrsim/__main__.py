"""python -m lwrsim: the lwrsim command."""

import sys

from .cli.app import main

sys.exit(main())
