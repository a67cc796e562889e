"""``python -m magswim.cli``: the ``magswim`` program (the same as the console script)."""

from . import main

if __name__ == "__main__":  # pragma: no cover
    main()
