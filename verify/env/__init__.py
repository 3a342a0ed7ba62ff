"""verify on a user's environment: making and stepping it, labelling what it shows, policies from
anywhere, rollouts as a black box, and exact analysis of an environment that exposes its model.
"""
