"""Parameters of the ``report`` stage (``report:`` in ``conf/config.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ReportConfig:
    """The ``report`` stage: which hypotheses (empty: ``params.yaml: hypotheses``), from
    which results (``fce``: the simulated runs; ``fce_lab``: a lab's own), where
    (``out_dir``; null: ``paths.reports_dir``)."""

    hypotheses: list[str]
    results: str
    out_dir: str | None

