"""``python -m blfcontrol``: the command line (:mod:`blfcontrol.cli`)."""

from .cli import entry

entry()
