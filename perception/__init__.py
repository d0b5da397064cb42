"""brickpile: perception."""
