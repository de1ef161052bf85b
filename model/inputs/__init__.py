"""ndfield.model.inputs: what physics knows about a room before any capture.

Modules, in the order the light travels:

- :mod:`~ndfield.model.inputs.site` — site files: place, weather, camera, crude model
- :mod:`~ndfield.model.inputs.weather` — hourly weather files (EPW, TMY3, TMY2)
- :mod:`~ndfield.model.inputs.sun` — sun positions and daylight hours
- :mod:`~ndfield.model.inputs.conditions` — the sun and weather of a list of hours
- :mod:`~ndfield.model.inputs.hours` — a site's daylight hours with their Perez skies; one
  hour's sky panorama
- :mod:`~ndfield.model.inputs.sky_perez1993` — Perez all-weather sky luminance maps
- :mod:`~ndfield.model.inputs.room` — the crude room model written by hand
- :mod:`~ndfield.model.inputs.glazing` — glazing transmittance at every angle (Fresnel panes)
- :mod:`~ndfield.model.inputs.sunpatch` — direct-sun patches of the crude room
- :mod:`~ndfield.model.inputs.sun_edges` — how far inside a window's edges the camera sees
  the sun: the hours whose glare the site file's edge positions decide
- :mod:`~ndfield.model.inputs.sky_patches` — Tregenza / Reinhart sky patches and the sky vector
- :mod:`~ndfield.model.inputs.radiosity` — patches on the room and its furniture, form
  factors with visibility, the radiosity operator, light through the windows, view rays
- :mod:`~ndfield.model.inputs.crude_render` — the crude model's render of any hour with all
  the light, as a precomputed daylight-coefficient operator, split by the light's path;
  the glazing fitted to captures
- :mod:`~ndfield.model.inputs.hour_inputs` — the per-hour physical inputs of the network

Nothing here imports :mod:`ndfield.model.learn` or :mod:`ndfield.model.glare`.
"""
