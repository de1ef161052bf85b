"""The parts of an ingest, each with one job (:func:`ndfield.capture.ingest.ingest` runs them).

* :mod:`~ndfield.capture.pipeline.scheduler` - share the cores and the memory between
  the frames decoded at once (threads, LibRaw's OpenMP threads, frames held ahead).
* :mod:`~ndfield.capture.pipeline.bracket_merge` - one bracket from decoded frames to a
  checked, merged capture: the frame check, the response, the merge, its warnings.
* :mod:`~ndfield.capture.pipeline.outputs` - write a capture: its header and its
  RGBE, OpenEXR and overflow-mask files, with their SHA-256.
"""
