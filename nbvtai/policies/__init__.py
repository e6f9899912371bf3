"""Policies: GenNBV's network for PPO, and the baseline planners."""
