"""The model of the game (paper §III): a team of finite MDPs, what its states mean, and what makes one.

Scenarios (TOML), the grid and Gymnasium toy-text team makers, labellings, the learning and
reward settings a scenario carries, and the policy files trained on a game. verify imports
this subpackage of learners and no other; it imports nothing of verify.
"""
