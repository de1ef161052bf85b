"""Learning relative to the crude model: its render as the base, its hardest guesses fitted
(:mod:`.room_fit`), the others checked (:mod:`.check`), its light paths re-weighted by the
captures (:mod:`.path_gains`)."""
