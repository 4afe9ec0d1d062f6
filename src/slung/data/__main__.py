"""``python -m slung.data solve|demos ...`` (the same as ``slung dataset ...``)."""

from slung.data.cli import main

if __name__ == "__main__":  # importing the module (pkgutil.walk_packages, docs tools) runs nothing
    raise SystemExit(main())
