"""DVC stage `report`: reports/fce.md with the verdicts and Fig 8-5 – 8-9."""

import hydra

from toothpbd.pipeline import register_stage_configs, run
from toothpbd.pipeline.report import report

register_stage_configs(__file__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg) -> None:
    run(report, cfg)


if __name__ == "__main__":
    main()
