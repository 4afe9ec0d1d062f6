"""``python -m slung.data solve|demos ...`` (the same as ``slung dataset ...``)."""

from slung.data.cli import main

raise SystemExit(main())
