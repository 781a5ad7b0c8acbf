"""The ``study`` command (also ``python -m study``): one module per sub-command, imported only when called."""
from study.cli.main import main

__all__ = ["main"]
