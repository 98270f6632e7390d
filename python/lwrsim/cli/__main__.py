"""`python -m lwrsim.cli`."""

from .app import main

raise SystemExit(main())
