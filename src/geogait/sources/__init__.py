"""Trial sources: where the optimiser's trials come from (a simulator, recorded files, MuJoCo, a robot)."""
