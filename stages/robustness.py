"""DVC stage `robustness`: one hypothesis's verdict over the rig's mechanisms, and its plan."""

import hydra

from toothpbd.pipeline import register_stage_configs, run
from toothpbd.pipeline.robustness import robustness

register_stage_configs(__file__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(robustness, cfg)


if __name__ == "__main__":
    main()
