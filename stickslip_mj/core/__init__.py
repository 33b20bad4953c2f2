"""The base every layer stands on; it knows no model.

Errors, progress, shipped files, versioned data files and their schema, atomic outputs, sweeps.
"""
