"""What runs show: optimal makespans, greedy rollouts, convergence rules, censored statistics,
reward alignment and the figures of a run.
"""
