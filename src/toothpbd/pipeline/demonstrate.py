"""The ``demonstrate`` stage: raw recordings (and their truth) from the dataset's generator."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from toothpbd.config import as_config, check_config
from toothpbd.data.recording import list_demos
from toothpbd.errors import ConfigError
from toothpbd.io import atomic_directory, output_set
from toothpbd.pipeline import LOG, paths
from toothpbd.reporting.figures import demonstrate_figures
from toothpbd.reporting.views import view_demo
from toothpbd.world.kinematic import generate_dataset
from toothpbd.world.recorder import record_dataset

GENERATORS = ("rig", "kinematic")


def demonstrate(cfg: Any) -> Path:
    """Generate ``<raw_root>/<dataset>/``; for the rig, also ``plots/demonstrate/``."""
    c = as_config(cfg)
    check_config(c)
    generator = c.dataset.generator
    if generator is None:
        raise ConfigError("dataset.generator", None,
                          f"dataset {c.dataset.name!r} is recorded data; there is nothing to "
                          "generate (choose a dataset with a generator, e.g. dataset=synthetic)")
    if generator not in GENERATORS:
        raise ConfigError("dataset.generator", generator, f"must be one of {list(GENERATORS)}")
    out = paths.dataset_dir(c.paths, c.dataset.name)
    p = paths.for_run(c.paths, c.dataset.name)
    plots = paths.plots(p, "demonstrate")
    index = paths.plots_index(p, "demonstrate")
    figures: list[Path] = []
    if generator == "rig":
        if not c.dataset.groups:
            raise ConfigError("dataset.groups", [], "the rig generator needs at least "
                              "one group of demonstrations")
        with output_set([index], [out, plots]) as tmp:   # the dataset and its figures together
            record_dataset(tmp[out], c.dataset, c.rig, c.demonstrator, c.seed)
            views = [view_demo(d, c.validation, c.repair, c.align,
                               {"pose": c.topics.pose, "wrench": c.topics.wrench})
                     for d in list_demos(tmp[out])]
            written = demonstrate_figures(views, tmp[plots], tmp[index], plots.name)
            figures = [plots / f.relative_to(tmp[plots]) for f in written]
    else:
        if c.dataset.kinematic is None:
            raise ConfigError("dataset.kinematic", None,
                              "the kinematic generator needs its parameters")
        with atomic_directory(out) as tmp_dir:
            generate_dataset(tmp_dir, c.dataset.kinematic, c.seed)
    LOG.info("demonstrate: %s: %d demonstrations recorded by the %s generator -> %s/, "
             "%d figures in %s/ (index %s)%s", c.dataset.name, len(list_demos(out)),
             generator, out, len(figures), plots, index,
             paths.scope_note(c.paths, p, c.dataset.name))
    return out
