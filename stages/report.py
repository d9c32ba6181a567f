"""DVC stage `report`: reports/fce.md with the verdicts and Fig 8-5 – 8-9."""

import hydra

from toothpbd.config import register_configs
from toothpbd.pipeline import run
from toothpbd.pipeline.report import report

register_configs()


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(report, cfg)


if __name__ == "__main__":
    main()
