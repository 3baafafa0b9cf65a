"""``python -m slaft``: the ``slaft`` program (:func:`slaft.cli.main`)."""

from .cli import main

if __name__ == "__main__":  # pragma: no branch
    main()
