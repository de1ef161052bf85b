"""ndfield.model.glare: predicted luminance -> glare figures and reports.

- :mod:`~ndfield.model.glare.view_projector` — fisheye views of many panoramas at once
- :mod:`~ndfield.model.glare.dgp` — Daylight Glare Probability as evalglare 3.06 computes it
- :mod:`~ndfield.model.glare.annual` — DGP of every predicted hour and view
- :mod:`~ndfield.model.glare.summary` — class shares, glare autonomy, EN 17037-style rating
- :mod:`~ndfield.model.glare.report` — the annual glare report (HTML, PNG, CSV)
- :mod:`~ndfield.model.glare.export` — predicted hours as Radiance pictures

Imports :mod:`ndfield.model.inputs` and :mod:`ndfield.model.learn`.
"""
