"""Reference implementations for verification (like ``numpy.testing``).

Plain, independent re-implementations of railvib models, written for
clarity rather than speed, against which the tests check the engine and
the benchmarks time it.  They are not part of the modelling API: they
support only the cases the tests need and may change without notice.

- :mod:`railvib.testing.timedomain_reference`: the time-domain train/track
  model (:func:`railvib.timedomain.simulate`) in NumPy/SciPy.
"""
