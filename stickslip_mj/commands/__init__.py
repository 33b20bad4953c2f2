"""Subcommands of the ``stickslip`` CLI, one module each (see :mod:`stickslip_mj.cli`)."""
