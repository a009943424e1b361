"""Studies: what the package does with runs of the models.

* :mod:`.compare` -- one comparison type (rows of an error budget) and its renderer;
* :mod:`.measure` -- amplitudes and frequencies measured on a run's trajectory;
* :mod:`.validate` -- full vs reduced vs closed forms, term by term;
* :mod:`.axes`, :mod:`.record`, :mod:`.sweep` -- parameter axes, a point's record, continuation along one axis;
* :mod:`.atlas` with :mod:`.store` and :mod:`.engine` -- maps of regimes and validity on dask.distributed;
* :mod:`.ringdown` -- the force switched off: energy ledger, time-resolved rates, closed forms.
"""
