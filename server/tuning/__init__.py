"""`vrobot tune`: the hysteresis k and the A/B map of Eq. (12) tuned over recorded sessions (optuna)."""
