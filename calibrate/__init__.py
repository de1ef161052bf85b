"""ndfield.calibrate: HDR captures -> calibrated, north-aligned luminance panoramas.

Vignetting correction, grey-card scaling, the luminous-overflow (solar corona)
fix from measured vertical illuminance, lens projections and panoramas
stitched from fisheyes.
"""
