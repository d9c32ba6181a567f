"""DVC stage `simulate`: the closed loop of Ch 7-1 on the learned models."""

import hydra

from toothpbd.config import register_configs
from toothpbd.pipeline import run
from toothpbd.pipeline.simulate import simulate

register_configs()


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(simulate, cfg)


if __name__ == "__main__":
    main()
