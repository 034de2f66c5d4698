"""2WD mobile-robot navigation (thesis section 4.2): obstacle avoidance, light following, both.

config (task.toml), arena (arena files), physics (numba sensors / kinematics / fitness terms),
controllers (D-VPLD, F-VPLD, ANN), fastsim (fused population kernel), stepsim (Evaluator path,
any backend), evolution, plots, baseline (per-step Python), bench, env (Gymnasium).
"""
