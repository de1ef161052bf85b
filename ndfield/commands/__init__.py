"""Subcommand modules of the ``ndfield`` command line (one ``register`` each)."""
