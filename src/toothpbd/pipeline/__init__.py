"""Stage bodies: each stage script in ``stages/`` calls one function of this package.

One module per DVC stage (:mod:`~toothpbd.pipeline.demonstrate`,
:mod:`~toothpbd.pipeline.transform`, :mod:`~toothpbd.pipeline.learn`,
:mod:`~toothpbd.pipeline.simulate`, :mod:`~toothpbd.pipeline.reproduce`,
:mod:`~toothpbd.pipeline.report`). These own a stage's file I/O — every path
comes from :mod:`toothpbd.pipeline.paths`, i.e. from ``paths:`` of the config,
which ``dvc.yaml`` reads too — turn the configuration into the parameters of
the library's algorithms, and write the stage's metrics.

Each stage logs one line when it succeeds (logger ``toothpbd.pipeline``, on
stdout under Hydra: ``conf/hydra/job_logging/toothpbd.yaml``): what it wrote and
its key numbers.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from typing import Any

from toothpbd.errors import ToothpbdError

LOG = logging.getLogger("toothpbd.pipeline")


def run(stage: Callable[[Any], Any], cfg: Any) -> None:
    """Run a stage body; on bad input print the error (no traceback) and exit 1."""
    try:
        stage(cfg)
    except ToothpbdError as exc:
        print(f"{stage.__name__}: {exc}", file=sys.stderr)
        sys.exit(1)
