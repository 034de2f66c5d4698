"""The thesis's tasks (installed as ``vpld_hw.tasks``).

Each task folder holds its architecture descriptions under ``arch/``; the
simulators, encoders and fitness functions arrive with the task issues.
"""
