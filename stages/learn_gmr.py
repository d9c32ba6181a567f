"""DVC stage `learn_gmr`: policy, tooth reaction model and ultimate-strength detector."""

import hydra

from toothpbd.pipeline import register_stage_configs, run
from toothpbd.pipeline.learn import learn_gmr

register_stage_configs(__file__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(learn_gmr, cfg)


if __name__ == "__main__":
    main()
