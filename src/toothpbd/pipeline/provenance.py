"""Which dataset processed data and models come from, so that no stage mixes datasets.

``transform`` writes ``<processed_dir>/provenance.json`` and ``learn_gmr`` writes
``<models_dir>/provenance.json`` (``paths.files.provenance``), each naming the
dataset. A stage that reads them on another dataset stops with an error naming
both, instead of learning or simulating from another dataset's results. Models
without the file (made by hand, or by a lab) are used as they are.
"""

from __future__ import annotations

import json
from pathlib import Path

from toothpbd.config.schema import PathsConfig
from toothpbd.errors import ConfigError
from toothpbd.io import write_json
from toothpbd.pipeline import paths


def write_provenance(path: str | Path, dataset: str) -> Path:
    """Write the provenance file ``path`` (:func:`toothpbd.pipeline.paths.provenance`
    of its directory): the directory's contents were computed from ``dataset``."""
    return write_json({"dataset": dataset}, Path(path))


def check_provenance(directory: str | Path, p: PathsConfig, dataset: str, what: str,
                     remedy: str) -> None:
    """Stop if ``directory`` was computed from another dataset than ``dataset``.

    Raises
    ------
    ConfigError
        Naming the directory's dataset and ``dataset`` (key ``dataset``), and
        ``remedy``: the stage to run first.
    """
    path = paths.provenance(directory, p)
    if not path.exists():
        return
    source = json.loads(path.read_text()).get("dataset")
    if source != dataset:
        raise ConfigError("dataset", dataset,
                          f"{what} in {directory}/ come from dataset {source!r} ({path}), "
                          f"not from {dataset!r}: {remedy}")
