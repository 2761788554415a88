"""``python -m oc_mod``: the ``oc-mod`` command line."""

from oc_mod.app.entry import main

if __name__ == "__main__":
    raise SystemExit(main())
