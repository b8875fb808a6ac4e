"""Subcommands of ``aroa``; each module registers its own parser."""
