vars:
  - params.yaml
  - conf/config.yaml:paths

stages:
  demonstrate:
    cmd: python stages/demonstrate.py dataset=synthetic
    deps:
      - stages/demonstrate.py
      - src/toothpbd/rig.py
      - src/toothpbd/demonstrator.py
      - src/toothpbd/recorder.py
      - src/toothpbd/synthetic.py
      - src/toothpbd/frames.py
      - src/toothpbd/views.py
      - src/toothpbd/plots.py
      - src/toothpbd/pipeline.py
      - src/toothpbd/config.py
      - src/toothpbd/io.py
      - src/toothpbd/recording.py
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
      - src/toothpbd/ingest.py
      - src/toothpbd/alignment.py
      - src/toothpbd/validation.py
      - src/toothpbd/recording.py
      - src/toothpbd/frames.py
      - src/toothpbd/preprocess.py
      - src/toothpbd/segment.py
      - src/toothpbd/analysis.py
      - src/toothpbd/control_vars.py
      - src/toothpbd/plots.py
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
      - src/toothpbd/learn.py
      - src/toothpbd/gmr.py
      - src/toothpbd/plots.py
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
      - src/toothpbd/simulate.py
      - src/toothpbd/learn.py
      - src/toothpbd/gmr.py
      - src/toothpbd/plots.py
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
      - src/toothpbd/fce.py
      - src/toothpbd/robot.py
      - src/toothpbd/stats.py
      - src/toothpbd/rig.py
      - src/toothpbd/demonstrator.py
      - src/toothpbd/recorder.py
      - src/toothpbd/ingest.py
      - src/toothpbd/alignment.py
      - src/toothpbd/validation.py
      - src/toothpbd/recording.py
      - src/toothpbd/frames.py
      - src/toothpbd/preprocess.py
      - src/toothpbd/segment.py
      - src/toothpbd/analysis.py
      - src/toothpbd/learn.py
      - src/toothpbd/gmr.py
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
      - src/toothpbd/report.py
      - src/toothpbd/plots.py
      - src/toothpbd/pipeline.py
      - ${paths.metrics_dir}/fce
      - ${paths.processed_dir}/fce
    params:
      - hypotheses
    outs:
      - reports:
          cache: false
