# The pipeline. Every path comes from `paths:` of conf/config.yaml (vars), which
# the code reads too; each stage's code deps are the modules it imports
# (tests/test_dvc_deps.py checks both ways); each stage tracks exactly the conf
# keys it reads. `execution:` (how many processes) is tracked by none.
vars:
  - params.yaml
  - conf/config.yaml:paths

stages:
  demonstrate:
    cmd: python stages/demonstrate.py dataset=synthetic
    deps:
      - stages/demonstrate.py
      - src/toothpbd/__init__.py
      - src/toothpbd/errors.py
      - src/toothpbd/io.py
      - src/toothpbd/analysis
      - src/toothpbd/config
      - src/toothpbd/data
      - src/toothpbd/experiments/__init__.py
      - src/toothpbd/experiments/params.py
      - src/toothpbd/learning/__init__.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/learning/params.py
      - src/toothpbd/learning/policy.py
      - src/toothpbd/learning/reaction.py
      - src/toothpbd/learning/segments.py
      - src/toothpbd/pipeline/__init__.py
      - src/toothpbd/pipeline/demonstrate.py
      - src/toothpbd/pipeline/paths.py
      - src/toothpbd/reporting/__init__.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/reporting/params.py
      - src/toothpbd/reporting/views.py
      - src/toothpbd/simulation/__init__.py
      - src/toothpbd/simulation/params.py
      - src/toothpbd/simulation/stability.py
      - src/toothpbd/world/__init__.py
      - src/toothpbd/world/demonstrator.py
      - src/toothpbd/world/kinematic.py
      - src/toothpbd/world/params.py
      - src/toothpbd/world/recorder.py
      - src/toothpbd/world/rig.py
    params:
      - conf/config.yaml:
          - seed
          - paths.raw_root
          - topics
          - validation
          - repair
          - align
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
      - ${paths.raw_root}/${dataset}
      - stages/transform.py
      - src/toothpbd/__init__.py
      - src/toothpbd/errors.py
      - src/toothpbd/io.py
      - src/toothpbd/analysis
      - src/toothpbd/config
      - src/toothpbd/data
      - src/toothpbd/experiments/__init__.py
      - src/toothpbd/experiments/params.py
      - src/toothpbd/learning/__init__.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/learning/params.py
      - src/toothpbd/learning/policy.py
      - src/toothpbd/learning/reaction.py
      - src/toothpbd/learning/segments.py
      - src/toothpbd/pipeline/__init__.py
      - src/toothpbd/pipeline/paths.py
      - src/toothpbd/pipeline/transform.py
      - src/toothpbd/reporting/__init__.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/reporting/params.py
      - src/toothpbd/reporting/views.py
      - src/toothpbd/simulation/__init__.py
      - src/toothpbd/simulation/params.py
      - src/toothpbd/simulation/stability.py
      - src/toothpbd/world/__init__.py
      - src/toothpbd/world/params.py
    params:
      - conf/config.yaml:
          - paths
          - topics
          - validation
          - repair
          - align
          - transform
    outs:
      - ${paths.processed_dir}/${paths.files.samples}
      - ${paths.processed_dir}/${paths.files.primitives}
      - ${paths.processed_dir}/${paths.files.changepoints}
      - ${paths.plots_dir}/transform:
          cache: false
    metrics:
      - ${paths.metrics_dir}/${paths.files.transform_metrics}:
          cache: false

  learn_gmr:
    cmd: python stages/learn_gmr.py dataset=${dataset}
    deps:
      - ${paths.processed_dir}/${paths.files.samples}
      - ${paths.processed_dir}/${paths.files.primitives}
      - ${paths.raw_root}/${dataset}
      - stages/learn_gmr.py
      - src/toothpbd/__init__.py
      - src/toothpbd/errors.py
      - src/toothpbd/io.py
      - src/toothpbd/analysis
      - src/toothpbd/config
      - src/toothpbd/data
      - src/toothpbd/experiments/__init__.py
      - src/toothpbd/experiments/params.py
      - src/toothpbd/learning/__init__.py
      - src/toothpbd/learning/comparison.py
      - src/toothpbd/learning/detector.py
      - src/toothpbd/learning/dmp.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/learning/params.py
      - src/toothpbd/learning/policy.py
      - src/toothpbd/learning/reaction.py
      - src/toothpbd/learning/segments.py
      - src/toothpbd/pipeline/__init__.py
      - src/toothpbd/pipeline/learn.py
      - src/toothpbd/pipeline/paths.py
      - src/toothpbd/reporting/__init__.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/reporting/params.py
      - src/toothpbd/reporting/views.py
      - src/toothpbd/simulation/__init__.py
      - src/toothpbd/simulation/params.py
      - src/toothpbd/simulation/stability.py
      - src/toothpbd/world/__init__.py
      - src/toothpbd/world/params.py
    params:
      - conf/config.yaml:
          - seed
          - learn
          - transform.resample_hz     # the detector reads the samples as the robot does:
          - transform.filter_tau_s    # through the causal filter of Eq (4-7)
          - transform.filter_mode
    outs:
      - ${paths.models_dir}
      - ${paths.plots_dir}/learn:
          cache: false
    metrics:
      - ${paths.metrics_dir}/${paths.files.learn_metrics}:
          cache: false

  simulate:
    cmd: python stages/simulate.py dataset=${dataset}
    deps:
      - ${paths.models_dir}
      - stages/simulate.py
      - src/toothpbd/__init__.py
      - src/toothpbd/errors.py
      - src/toothpbd/io.py
      - src/toothpbd/analysis
      - src/toothpbd/config
      - src/toothpbd/data
      - src/toothpbd/experiments/__init__.py
      - src/toothpbd/experiments/params.py
      - src/toothpbd/learning/__init__.py
      - src/toothpbd/learning/detector.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/learning/params.py
      - src/toothpbd/learning/policy.py
      - src/toothpbd/learning/reaction.py
      - src/toothpbd/learning/segments.py
      - src/toothpbd/pipeline/__init__.py
      - src/toothpbd/pipeline/paths.py
      - src/toothpbd/pipeline/simulate.py
      - src/toothpbd/reporting/__init__.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/reporting/params.py
      - src/toothpbd/reporting/views.py
      - src/toothpbd/simulation
      - src/toothpbd/world/__init__.py
      - src/toothpbd/world/params.py
    params:
      - conf/config.yaml:
          - seed
          - simulate
    outs:
      - ${paths.processed_dir}/${paths.files.simulation}
      - ${paths.plots_dir}/simulate:
          cache: false
    metrics:
      - ${paths.metrics_dir}/${paths.files.simulate_metrics}:
          cache: false

  reproduce:
    matrix:
      hypothesis: ${hypotheses}
    cmd: python stages/reproduce.py hypothesis=${item.hypothesis}
    deps:
      - ${paths.models_dir}
      - stages/reproduce.py
      - src/toothpbd/__init__.py
      - src/toothpbd/errors.py
      - src/toothpbd/io.py
      - src/toothpbd/analysis
      - src/toothpbd/config
      - src/toothpbd/data
      - src/toothpbd/experiments/__init__.py
      - src/toothpbd/experiments/control_node.py
      - src/toothpbd/experiments/experiment.py
      - src/toothpbd/experiments/hypothesis.py
      - src/toothpbd/experiments/measures.py
      - src/toothpbd/experiments/params.py
      - src/toothpbd/experiments/stats.py
      - src/toothpbd/experiments/trials.py
      - src/toothpbd/experiments/verdict.py
      - src/toothpbd/learning/__init__.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/learning/params.py
      - src/toothpbd/learning/policy.py
      - src/toothpbd/pipeline/__init__.py
      - src/toothpbd/pipeline/paths.py
      - src/toothpbd/pipeline/reproduce.py
      - src/toothpbd/pipeline/runtime.py
      - src/toothpbd/reporting/__init__.py
      - src/toothpbd/reporting/params.py
      - src/toothpbd/simulation/__init__.py
      - src/toothpbd/simulation/params.py
      - src/toothpbd/simulation/stability.py
      - src/toothpbd/world/__init__.py
      - src/toothpbd/world/demonstrator.py
      - src/toothpbd/world/params.py
      - src/toothpbd/world/recorder.py
      - src/toothpbd/world/rig.py
      - src/toothpbd/world/robot.py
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
      - ${paths.raw_root}/${paths.files.fce}/${item.hypothesis}
      - ${paths.processed_dir}/${paths.files.fce}/${item.hypothesis}
    metrics:
      - ${paths.metrics_dir}/${paths.files.fce}/${item.hypothesis}.json:
          cache: false

  report:
    cmd: python stages/report.py
    deps:
      - ${paths.metrics_dir}/${paths.files.fce}
      - ${paths.processed_dir}/${paths.files.fce}
      - stages/report.py
      - src/toothpbd/__init__.py
      - src/toothpbd/errors.py
      - src/toothpbd/io.py
      - src/toothpbd/analysis
      - src/toothpbd/config
      - src/toothpbd/data
      - src/toothpbd/experiments/__init__.py
      - src/toothpbd/experiments/params.py
      - src/toothpbd/learning/__init__.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/learning/params.py
      - src/toothpbd/learning/policy.py
      - src/toothpbd/learning/reaction.py
      - src/toothpbd/learning/segments.py
      - src/toothpbd/pipeline/__init__.py
      - src/toothpbd/pipeline/paths.py
      - src/toothpbd/pipeline/report.py
      - src/toothpbd/reporting/__init__.py
      - src/toothpbd/reporting/decimate.py
      - src/toothpbd/reporting/demo_record.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/reporting/indexes.py
      - src/toothpbd/reporting/page.py
      - src/toothpbd/reporting/params.py
      - src/toothpbd/reporting/report.py
      - src/toothpbd/reporting/report_html.py
      - src/toothpbd/reporting/views.py
      - src/toothpbd/simulation/__init__.py
      - src/toothpbd/simulation/params.py
      - src/toothpbd/simulation/stability.py
      - src/toothpbd/world/__init__.py
      - src/toothpbd/world/params.py
    params:
      - hypotheses
      - conf/config.yaml:
          - report
          - viewer
    outs:
      - ${paths.reports_dir}:
          cache: false
