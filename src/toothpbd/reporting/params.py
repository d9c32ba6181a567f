"""Parameters of the ``report`` stage (``report:`` in ``conf/config.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass

from toothpbd.errors import require


@dataclass
class ReportConfig:
    """The ``report`` stage: which hypotheses (empty: ``params.yaml: hypotheses``), from
    which results (``fce``: the simulated runs; ``fce_lab``: a lab's own), where
    (``out_dir``; null: ``paths.reports_dir``)."""

    hypotheses: list[str]
    results: str
    out_dir: str | None



@dataclass
class ViewerConfig:
    """The interactive viewer (``toothpbd view``, ``reports/fce.html``; docs/viewer.md):
    at most ``max_points`` samples of each stream per page (decimated for display
    only), pages written under ``out_dir`` unless ``--out`` says otherwise."""

    max_points: int
    out_dir: str


def check_viewer(v: ViewerConfig) -> None:
    """Reject viewer settings that cannot be used, naming the key."""
    require(v.max_points >= 100, "viewer.max_points", v.max_points,
            "must be >= 100 (samples of one stream on a page)")
    require(bool(v.out_dir), "viewer.out_dir", v.out_dir, "must not be empty")
