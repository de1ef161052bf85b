"""ndfield.model: calibrated captures -> a year of luminance maps and glare.

Site and weather, sun positions, Perez skies, sun patches from a crude room
model, the two-branch dense network, annual prediction and DGP.
"""
