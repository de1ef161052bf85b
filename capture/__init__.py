"""ndfield.capture: camera card -> merged HDR captures.

Reads JPEG, TIFF and camera RAW files, groups them into brackets by EXIF,
recovers the camera response (Debevec & Malik 1997), merges each bracket into
HDR and records everything in a SQLite catalog.
"""
