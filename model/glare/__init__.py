"""ndfield.model.glare: predicted luminance -> glare figures and reports.

- :mod:`~ndfield.model.glare.view_projector` — fisheye views of many panoramas at once
- :mod:`~ndfield.model.glare.dgp` — Daylight Glare Probability as evalglare 3.06 computes it
  (the method, batched over views), with its pieces:
  :mod:`~ndfield.model.glare.fisheye_geometry` (pixel directions and solid angles),
  :mod:`~ndfield.model.glare.dgp_formulas` (position index, DGP, classes) and
  :mod:`~ndfield.model.glare.glare_sources` (grouping of source pixels)
- :mod:`~ndfield.model.glare.panorama_dgp` — DGP of views cut from panoramas (the annual path)
- :mod:`~ndfield.model.glare.annual` — DGP of every predicted hour and view
- :mod:`~ndfield.model.glare.summary` — class shares, glare autonomy, EN 17037-style rating
- :mod:`~ndfield.model.glare.report` — the annual glare report (HTML, PNG, CSV)
- :mod:`~ndfield.model.glare.export` — predicted hours as Radiance pictures

Imports :mod:`ndfield.model.inputs` and :mod:`ndfield.model.learn`.
"""
