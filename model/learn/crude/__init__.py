"""Learning relative to the crude model: its render as the base, its guesses checked, its
light paths re-weighted by the captures."""
