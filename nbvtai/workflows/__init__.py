"""Workflows: what a command runs from a config to its files.

``train`` (PPO runs, their exact resume and export), ``experiment`` (named variants of a training config,
trained and evaluated into one table), ``evaluate`` (a policy over a dataset split into a report),
``imitation`` (behaviour cloning of a planner before PPO) and ``scale_out`` (the same work on a Ray
cluster, the only module that imports Ray).
"""
