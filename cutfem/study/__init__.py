"""Parameter studies: a base scene, the values to vary, the quantities to collect.

The format and the outputs are documented in ``docs/study.md``.

``cutfem.study`` is this package, and calling it runs a study (it is :func:`run_study`)::

    import cutfem

    result = cutfem.study("docs/examples/dcb_study.toml", out="out/dcb-study",
                          scheduler="serial")
    result.rows            # one dict per variant: parameters, quantities, status, error

Every variant is one task: in this process (``scheduler="serial"``), on a local Dask cluster
(``"local"``, one worker process per core) or on a running Dask scheduler (its address). The
table is the same wherever the variants run. Modules: :mod:`~cutfem.study.schema` (the study
file), :mod:`~cutfem.study.variants` (key paths, grid, hashes), :mod:`~cutfem.study.quantities`,
:mod:`~cutfem.study.execute` (the task runner, shared with the validation report),
:mod:`~cutfem.study.runner`, :mod:`~cutfem.study.tables`, :mod:`~cutfem.study.plots`.
"""

from __future__ import annotations

import sys
import types

from .execute import TaskFailure, TaskRunner
from .runner import StudyResult, run_study
from .schema import (
    STUDY_SCHEMA,
    CollectSpec,
    RangeSpec,
    RunSpec,
    StudySpec,
    Variant,
    VarySpec,
    load_study,
    validate_study_dict,
)
from .tables import read_results

__all__ = [
    "STUDY_SCHEMA", "CollectSpec", "RangeSpec", "RunSpec", "StudyResult", "StudySpec",
    "TaskFailure", "TaskRunner", "Variant", "VarySpec", "load_study", "read_results",
    "run_study", "validate_study_dict",
]


class _CallableModule(types.ModuleType):
    """The package itself is callable: ``cutfem.study(...)`` is :func:`run_study`."""

    def __call__(self, *args, **kwargs) -> StudyResult:
        return run_study(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
