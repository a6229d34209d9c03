"""The core model: geometry, the arm, scenarios, the workspace, the checker and the time law.

Nothing here imports a planner, MuJoCo or matplotlib; everything else builds on it.
"""
