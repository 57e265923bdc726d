"""``python -m dmptools`` (and ``torchrun -m dmptools``): the command line."""

from dmptools.cli import main

main()
