"""Q-learning: centralized (eq. 4.13) and semi-decentralized (Algorithm 1) on the product, their
compiled kernels, and tabular Q-learning on any environment through the spec wrappers.
"""
