"""brickpile: sampler."""
