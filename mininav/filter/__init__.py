"""The minimally invasive QP of Remark 5: per state (:class:`MinimallyInvasiveFilter`) and batched."""

from __future__ import annotations

from .batch import BatchInfo, filter_batch
from .qp import MinimallyInvasiveFilter

__all__ = ["BatchInfo", "MinimallyInvasiveFilter", "filter_batch"]
