"""DVC stage `robustness`: one hypothesis's verdict over the rig's mechanisms, and its plan."""

import hydra

from toothpbd.config import register_configs
from toothpbd.pipeline import run
from toothpbd.pipeline.robustness import robustness

register_configs()


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(robustness, cfg)


if __name__ == "__main__":
    main()
