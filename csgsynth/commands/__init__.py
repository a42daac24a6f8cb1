"""Subcommands of the csgsynth CLI, one module each (see csgsynth.cli)."""
