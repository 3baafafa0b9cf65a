"""``python -m slaft``: the ``slaft`` program (:func:`slaft.cli.entry`)."""

from .cli import entry

if __name__ == "__main__":  # pragma: no branch
    entry()
