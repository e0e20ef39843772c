"""Parameter studies: one study file, many scenarios, run on Dask (a laptop or a cluster).

>>> from railvib import sweep
>>> study = sweep.load_study("speeds.toml")          # validated: every case a whole scenario
>>> result = sweep.run(study)                         # a LocalCluster, or client=your Client
>>> result.write("out/")                              # cases.csv, bands.csv, study.nc, study.html

See :mod:`railvib.sweep.study` (the file format), :mod:`railvib.sweep.execute`
(the task graph on dask.distributed), :mod:`railvib.sweep.cache` (the shared
content-addressed cache) and :mod:`railvib.sweep.outputs` (the tables and the page).
"""

from railvib.sweep.cache import StudyCache
from railvib.sweep.execute import CaseFailure, CaseResult, StudyResult, local_cluster, run
from railvib.sweep.study import Case, Study, StudyError, load_study, resolve_key

__all__ = ["Case", "Study", "StudyError", "load_study", "resolve_key", "run", "StudyResult",
           "CaseResult", "CaseFailure", "StudyCache", "local_cluster"]
