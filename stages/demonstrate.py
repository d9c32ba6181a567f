"""DVC stage `demonstrate`: generate the raw recordings of a dataset with a generator."""

import hydra

from toothpbd.pipeline import register_stage_configs, run
from toothpbd.pipeline.demonstrate import demonstrate

register_stage_configs(__file__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(demonstrate, cfg)


if __name__ == "__main__":
    main()
