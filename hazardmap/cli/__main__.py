"""``python -m hazardmap.cli``: the same as the ``hazardmap`` console script."""

from hazardmap.cli.main import console_main

if __name__ == "__main__":  # pragma: no branch
    console_main()
