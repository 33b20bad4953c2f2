"""matplotlib figures drawn from result objects (``ax=None``, they return their artists)."""
