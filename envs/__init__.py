"""brickpile: envs."""
