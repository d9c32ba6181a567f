"""DVC stage `reproduce`: one hypothesis's Factor-Controlled Experiment (Ch 7-2, 7-3, 8-2)."""

import hydra

from toothpbd.pipeline import register_stage_configs, run
from toothpbd.pipeline.reproduce import reproduce

register_stage_configs(__file__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(reproduce, cfg)


if __name__ == "__main__":
    main()
