"""DVC stage `transform`: raw recordings → validated, aligned samples and QC metrics."""

import hydra

from toothpbd.config import register_configs
from toothpbd.pipeline import run
from toothpbd.pipeline.transform import transform

register_configs()


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(transform, cfg)


if __name__ == "__main__":
    main()
