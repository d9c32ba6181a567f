"""DVC stage `demonstrate`: generate the raw recordings of a dataset with a generator."""

import hydra

from toothpbd.config import register_configs
from toothpbd.pipeline import run
from toothpbd.pipeline.demonstrate import demonstrate

register_configs()


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(demonstrate, cfg)


if __name__ == "__main__":
    main()
