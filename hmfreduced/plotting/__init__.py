"""Drawing: every figure the package makes, in one style (:mod:`.style`: PRE widths, 300 dpi PNG + PDF, mathtext,
colour-blind-safe colours, no text over data), from data computed elsewhere.

* :mod:`.figures` -- the paper's Figs. 1-4 from the pipeline's panels;
* :mod:`.maps` -- the atlas's regime and validity maps, a sweep's hysteresis;
* :mod:`.ringdown` -- the ring-down figure.
"""
