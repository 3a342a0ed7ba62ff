"""Runs and studies: the run directory of ``tlkit train`` and the sweeps of ``tlkit sweep``.
"""
