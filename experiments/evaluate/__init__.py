"""Evaluation of perception, apart from the runtime packages (nothing in them imports this).

- ``perception``: ``python -m experiments.evaluate.perception``, patch, P(c_ij), sampler and
  hypothesis figures on simulated frames or (``--osd DIR``) on labelled OSD frames.
- ``osd``: those figures and the decisions the rules take on OSD frames; ``osd_scenes`` reads
  the OSD data set (also used to fit the pair model and the sensor model).
- ``quality``: patch and probability scores against ground truth; ``plot``: their figures;
  ``frames``: labelled simulated frames (``BrickPile-v0`` resets).
"""
