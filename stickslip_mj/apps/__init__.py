"""Whole jobs built from the library: the demo, the study, the Gymnasium environments."""
