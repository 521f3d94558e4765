"""Implementations of the ``mrsan`` subcommands, one module each."""
