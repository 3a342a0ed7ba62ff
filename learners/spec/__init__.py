"""The spec on a model: the FSA-augmented product (paper Definition 6), progress-guard robustness,
the reward designs (eqs. 3.10, 3.11, 4.14) and the spec monitor the environment wrappers run.
"""
