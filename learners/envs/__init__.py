"""Environment faces: the game as a PettingZoo ``ParallelEnv``, a spec put on any Gymnasium or
PettingZoo environment, and finite spaces numbered for tables.
"""
