"""Offline motion planning for the position-servo robot: a ZMP-feasible re-plan of a trajectory
(:mod:`.balance`), footsteps of a retargeted walk (:mod:`.footsteps`), the walk regenerated from them
(:mod:`.footstep_gait`, :mod:`.footstep_plan`)."""
