"""Command-line front ends, one module per command group (see granmix.cli)."""
