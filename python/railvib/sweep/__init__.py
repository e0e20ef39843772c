"""Parameter studies: one study file, many scenarios, run on Dask (a laptop or a cluster).

>>> from railvib import sweep
>>> study = sweep.load_study("speeds.toml")          # validated: every case a whole scenario
>>> result = sweep.run(study)                         # a LocalCluster, or client=your Client
>>> result.write("out/")                              # cases.csv, bands.csv, study.nc, study.html

See :mod:`railvib.sweep.study` (the file format), :mod:`railvib.sweep.execute`
(the task graph on dask.distributed), :mod:`railvib.sweep.cache` (the shared
content-addressed cache) and :mod:`railvib.sweep.outputs` (the tables and the page).
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from railvib.sweep.cache import StudyCache
    from railvib.sweep.execute import CaseFailure, CaseResult, StudyResult, local_cluster, run
    from railvib.sweep.study import Case, Study, StudyError, load_study, resolve_key

#: Where each name of the package lives: imported on first use, so that ``railvib run``
#: (whose parser lists the ``sweep`` subcommand, and whose cache is a
#: :class:`StudyCache`) does not import the study machinery (Dask, the task graph).
_HOME = {"StudyCache": "cache", "CaseFailure": "execute", "CaseResult": "execute",
         "StudyResult": "execute", "local_cluster": "execute", "run": "execute", "Case": "study",
         "Study": "study", "StudyError": "study", "load_study": "study", "resolve_key": "study"}
_SUBMODULES = frozenset({"cache", "command", "execute", "outputs", "study"})


def __getattr__(name: str):
    import importlib

    if name in _HOME:
        return getattr(importlib.import_module(f"railvib.sweep.{_HOME[name]}"), name)
    if name in _SUBMODULES:
        return importlib.import_module(f"railvib.sweep.{name}")
    raise AttributeError(f"module 'railvib.sweep' has no attribute {name!r}")

__all__ = ["Case", "Study", "StudyError", "load_study", "resolve_key", "run", "StudyResult",
           "CaseResult", "CaseFailure", "StudyCache", "local_cluster"]
