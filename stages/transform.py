"""DVC stage `transform`: raw recordings → validated, aligned samples and QC metrics."""

import hydra

from toothpbd.pipeline import register_stage_configs, run
from toothpbd.pipeline.transform import transform

register_stage_configs(__file__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(transform, cfg)


if __name__ == "__main__":
    main()
