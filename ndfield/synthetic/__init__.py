"""ndfield.synthetic: generators of known truth, for tests, benchmarks and the demo.

Nothing in the stages (:mod:`ndfield.capture`, :mod:`ndfield.calibrate`,
:mod:`ndfield.model`) or the core imports this package; it imports them.

- :mod:`~ndfield.synthetic.scene` — procedural radiance of a daylit room with a window
- :mod:`~ndfield.synthetic.camera` — a fisheye camera with a known response
- :mod:`~ndfield.synthetic.card` — camera cards: bracketed JPEGs or DNGs with real EXIF
- :mod:`~ndfield.synthetic.meter_sim` — simulated serial meters on a pseudo-terminal
- :mod:`~ndfield.synthetic.site` — physically based panoramas of a crude room (the truth),
  through the stage's radiosity
- :mod:`~ndfield.synthetic.year` — a site's hours rendered into a panorama folder
- :mod:`~ndfield.synthetic.captures` — the synthetic site shot by the synthetic camera
- :mod:`~ndfield.synthetic.glare_scenes` — fisheye glare scenes with known sources
- :mod:`~ndfield.synthetic.demo` — ``ndfield demo``: the whole toolkit, start to finish
"""
