"""ndfield.model.learn: learning a room's light from a month of captures.

Modules, in the order a training set travels:

- :mod:`~ndfield.model.learn.crude` — learning relative to the crude model:
  :mod:`~ndfield.model.learn.crude.room_fit` (its glazing fall-off and the height
  and distance of buildings outside fitted to the captures),
  :mod:`~ndfield.model.learn.crude.check` (its glazing, reflectances, window views
  and missing furniture checked against the captures),
  :mod:`~ndfield.model.learn.crude.path_gains` (its light paths re-weighted by gains
  fitted to the captures: the default model, no network) and
  :mod:`~ndfield.model.learn.crude.base` (the crude or path-gains render a log-ratio
  network corrects, and the training targets)
- :mod:`~ndfield.model.learn.preprocess` — feature scaling and the luminance transform
- :mod:`~ndfield.model.learn.dataset` — per-pixel training sets and feature tables
- :mod:`~ndfield.model.learn.training_set` — a training set from a panorama folder
- :mod:`~ndfield.model.learn.selection` — which captured hours to train on
- :mod:`~ndfield.model.learn.coverage` — how far an hour lies from the training hours
- :mod:`~ndfield.model.learn.network` — the two-branch dense network (Liu 2019)
- :mod:`~ndfield.model.learn.losses` — training losses
- :mod:`~ndfield.model.learn.train` — the training loop
- :mod:`~ndfield.model.learn.metrics` — accuracy metrics of luminance panoramas
- :mod:`~ndfield.model.learn.model_file` — weights plus what is needed to use them
- :mod:`~ndfield.model.learn.predict` — predictions streamed to a store on disk
- :mod:`~ndfield.model.learn.workflow` — train on a folder and predict a year, end to end

Imports :mod:`ndfield.model.inputs`; never :mod:`ndfield.model.glare`.
"""
