"""brickpile: experiments."""
