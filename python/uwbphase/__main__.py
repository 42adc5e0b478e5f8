"""``python -m uwbphase`` is the ``uwbphase`` command."""

from .cli import main

raise SystemExit(main())
