vars:
  - params.yaml
  - conf/config.yaml:paths

stages:
  demonstrate:
    cmd: python stages/demonstrate.py dataset=synthetic
    deps:
      - stages/demonstrate.py
      - src/toothpbd/world/rig.py
      - src/toothpbd/world/demonstrator.py
      - src/toothpbd/world/recorder.py
      - src/toothpbd/world/kinematic.py
      - src/toothpbd/analysis/frames.py
      - src/toothpbd/reporting/views.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/pipeline.py
      - src/toothpbd/config.py
      - src/toothpbd/io.py
      - src/toothpbd/data/recording.py
    params:
      - conf/config.yaml:
          - seed
          - paths.raw_root
      - conf/dataset/synthetic.yaml:
      - conf/rig/default.yaml:
      - conf/demonstrator/default.yaml:
    outs:
      - ${paths.raw_root}/synthetic
      - ${paths.plots_dir}/demonstrate:
          cache: false

  transform:
    cmd: python stages/transform.py dataset=${dataset}
    deps:
      - stages/transform.py
      - ${paths.raw_root}/${dataset}
      - src/toothpbd/data/ingest.py
      - src/toothpbd/data/alignment.py
      - src/toothpbd/data/validation.py
      - src/toothpbd/data/recording.py
      - src/toothpbd/analysis/frames.py
      - src/toothpbd/analysis/preprocess.py
      - src/toothpbd/analysis/segment.py
      - src/toothpbd/analysis/analyse.py
      - src/toothpbd/analysis/control_vars.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/pipeline.py
      - src/toothpbd/config.py
      - src/toothpbd/io.py
    params:
      - conf/config.yaml:
          - paths
          - topics
          - validation
          - repair
          - align
          - transform
    outs:
      - ${paths.processed_dir}/samples.parquet
      - ${paths.processed_dir}/primitives.parquet
      - ${paths.processed_dir}/changepoints.parquet
      - ${paths.plots_dir}/transform:
          cache: false
    metrics:
      - ${paths.metrics_dir}/transform.json:
          cache: false

  learn_gmr:
    cmd: python stages/learn_gmr.py dataset=${dataset}
    deps:
      - stages/learn_gmr.py
      - ${paths.processed_dir}/samples.parquet
      - ${paths.processed_dir}/primitives.parquet
      - ${paths.raw_root}/${dataset}
      - src/toothpbd/learning/learn.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/pipeline.py
      - src/toothpbd/config.py
      - src/toothpbd/io.py
    params:
      - conf/config.yaml:
          - seed
          - learn
    outs:
      - ${paths.models_dir}
      - ${paths.plots_dir}/learn:
          cache: false
    metrics:
      - ${paths.metrics_dir}/learn.json:
          cache: false

  simulate:
    cmd: python stages/simulate.py dataset=${dataset}
    deps:
      - stages/simulate.py
      - ${paths.models_dir}
      - src/toothpbd/simulation/closed_loop.py
      - src/toothpbd/simulation/state.py
      - src/toothpbd/simulation/models.py
      - src/toothpbd/simulation/decision.py
      - src/toothpbd/simulation/detector.py
      - src/toothpbd/simulation/controller.py
      - src/toothpbd/simulation/environment.py
      - src/toothpbd/simulation/dynamics.py
      - src/toothpbd/learning/learn.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/pipeline.py
      - src/toothpbd/config.py
      - src/toothpbd/io.py
    params:
      - conf/config.yaml:
          - seed
          - simulate
    outs:
      - ${paths.processed_dir}/simulation
      - ${paths.plots_dir}/simulate:
          cache: false
    metrics:
      - ${paths.metrics_dir}/simulate.json:
          cache: false

  reproduce:
    matrix:
      hypothesis: ${hypotheses}
    cmd: python stages/reproduce.py hypothesis=${item.hypothesis}
    deps:
      - stages/reproduce.py
      - ${paths.models_dir}
      - src/toothpbd/experiments/fce.py
      - src/toothpbd/world/robot.py
      - src/toothpbd/experiments/stats.py
      - src/toothpbd/world/rig.py
      - src/toothpbd/world/demonstrator.py
      - src/toothpbd/world/recorder.py
      - src/toothpbd/data/ingest.py
      - src/toothpbd/data/alignment.py
      - src/toothpbd/data/validation.py
      - src/toothpbd/data/recording.py
      - src/toothpbd/analysis/frames.py
      - src/toothpbd/analysis/preprocess.py
      - src/toothpbd/analysis/segment.py
      - src/toothpbd/analysis/analyse.py
      - src/toothpbd/learning/learn.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/pipeline.py
      - src/toothpbd/config.py
      - src/toothpbd/io.py
    params:
      - conf/config.yaml:
          - seed
          - robot
          - fce
          - topics
          - validation
          - repair
          - align
          - transform
      - conf/hypothesis/${item.hypothesis}.yaml:
      - conf/rig/default.yaml:
      - conf/demonstrator/default.yaml:
    outs:
      - ${paths.raw_root}/fce/${item.hypothesis}
      - ${paths.processed_dir}/fce/${item.hypothesis}
    metrics:
      - ${paths.metrics_dir}/fce/${item.hypothesis}.json:
          cache: false

  report:
    cmd: python stages/report.py
    deps:
      - stages/report.py
      - src/toothpbd/reporting/report.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/pipeline.py
      - ${paths.metrics_dir}/fce
      - ${paths.processed_dir}/fce
    params:
      - hypotheses
    outs:
      - reports:
          cache: false
