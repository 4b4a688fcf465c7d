"""``python -m incipient`` is the ``incipient`` command."""

from .cli import main

main()
