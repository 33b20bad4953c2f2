"""The one exception of the controllers half: a world, scenario or setting that cannot be used."""

from __future__ import annotations


class ScenarioError(ValueError):
    """A world or scenario that cannot be used; the message is one line naming the element.

    The ``stickslip`` command line prints it as one line with exit status 2, as it does a
    :class:`stickslip_mj.core.errors.UserError`.
    """
