"""CLI sub-commands, one module each (see ``megapick.cli``)."""
