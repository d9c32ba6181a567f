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
from pathlib import Path
from typing import Any

from toothpbd.errors import ToothpbdError

LOG = logging.getLogger("toothpbd.pipeline")


def register_stage_configs(script: str) -> None:
    """What the stage script ``script`` (its ``__file__``) does before ``@hydra.main``:
    register the schema and the datasets (:func:`~toothpbd.config.register_configs`),
    and check that the config files its command line selects are YAML, each where
    Hydra finds it (its ``../conf``, or ``--config-path``; a lab's ``--config-dir`` and
    ``hydra.searchpath``), else name the file, line and column, and exit 1: Hydra would
    end in a traceback."""
    from hydra._internal.utils import get_args_parser

    from toothpbd.config import check_selected_yaml, register_configs
    from toothpbd.config.store import raw_root_overrides

    args, _ = get_args_parser().parse_known_args(sys.argv[1:])
    for root in raw_root_overrides(args.overrides) or [None]:
        register_configs(root)
    config_path = args.config_path or "../conf"
    if "://" in config_path:
        return            # a package's configuration: Hydra's to read
    conf = (Path(script).resolve().parent / config_path).resolve()
    try:
        check_selected_yaml(args.overrides, conf, config_dir=args.config_dir,
                            config_name=args.config_name or "config")
    except ToothpbdError as exc:
        print(f"{Path(script).stem}: {exc}", file=sys.stderr)
        sys.exit(1)


def run(stage: Callable[[Any], Any], cfg: Any) -> None:
    """Run a stage body; on bad input print the error (no traceback) and exit 1."""
    try:
        stage(cfg)
    except ToothpbdError as exc:
        print(f"{stage.__name__}: {exc}", file=sys.stderr)
        sys.exit(1)
