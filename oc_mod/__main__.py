"""``python -m oc_mod``: the ``oc-mod`` command line."""

from oc_mod.app.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
