"""DVC stage `simulate`: the closed loop of Ch 7-1 on the learned models."""

import hydra

from toothpbd.pipeline import register_stage_configs, run
from toothpbd.pipeline.simulate import simulate

register_stage_configs(__file__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(simulate, cfg)


if __name__ == "__main__":
    main()
