"""brickpile: agents."""
