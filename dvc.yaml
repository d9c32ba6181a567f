# The pipeline. Every path comes from `paths:` of conf/config.yaml (vars), which
# the code reads too; each stage's code deps are the modules it imports
# (tests/test_dvc_deps.py checks both ways); each stage tracks exactly the conf
# keys it reads. `execution:` (how many processes) is tracked by none.
#
# Every command runs through stages/python, which finds the project's interpreter
# (.venv/bin/python, or $TOOTHPBD_PYTHON), so no virtual environment needs to be
# activated. Every output is cached, so the run cache restores a stage whose
# params and deps come back to an earlier state, except the small flat metrics
# and plot series under ${paths.metrics_dir}/${paths.files.summary}/, which are
# committed to git (cache: false) so that `dvc metrics diff`, `dvc exp show` and
# `dvc plots diff` compare any two revisions (docs/configuration.md). Those are
# declared as `metrics:` and `plots:`, never as `outs:`: an uncached entry of
# `outs:` keeps DVC from saving the stage in its run cache.
vars:
  - params.yaml
  - conf/config.yaml:paths

stages:
  demonstrate:
    cmd: stages/python stages/demonstrate.py dataset=synthetic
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
      - ${paths.plots_dir}/demonstrate
      - ${paths.plots_dir}/demonstrate.md

  transform:
    cmd: stages/python stages/transform.py dataset=${dataset}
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
      - src/toothpbd/pipeline/provenance.py
      - src/toothpbd/pipeline/summary.py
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
      - ${paths.processed_dir}/${paths.files.provenance}
      - ${paths.metrics_dir}/${paths.files.transform_metrics}
      - ${paths.plots_dir}/transform
      - ${paths.plots_dir}/transform.md
    plots:
      - ${paths.metrics_dir}/${paths.files.summary}/transform_slope.csv:
          cache: false
          x: primitive
          y: pig_tx_slope_Nm_per_rad
    metrics:
      - ${paths.metrics_dir}/${paths.files.summary}/${paths.files.transform_metrics}:
          cache: false

  learn_gmr:
    cmd: stages/python stages/learn_gmr.py dataset=${dataset}
    deps:
      - ${paths.processed_dir}/${paths.files.samples}
      - ${paths.processed_dir}/${paths.files.primitives}
      - ${paths.processed_dir}/${paths.files.provenance}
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
      - src/toothpbd/pipeline/provenance.py
      - src/toothpbd/pipeline/summary.py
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
      - ${paths.metrics_dir}/${paths.files.learn_metrics}
      - ${paths.plots_dir}/learn
    metrics:
      - ${paths.metrics_dir}/${paths.files.summary}/${paths.files.learn_metrics}:
          cache: false

  simulate:
    cmd: stages/python stages/simulate.py dataset=${dataset}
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
      - src/toothpbd/pipeline/provenance.py
      - src/toothpbd/pipeline/simulate.py
      - src/toothpbd/pipeline/summary.py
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
      - ${paths.metrics_dir}/${paths.files.simulate_metrics}
      - ${paths.plots_dir}/simulate
    plots:
      - ${paths.metrics_dir}/${paths.files.summary}/simulate_tracking.csv:
          cache: false
          x: t_s
          y: pig_angle_rad
      - ${paths.metrics_dir}/${paths.files.summary}/simulate_slope.csv:
          cache: false
          x: primitive
          y: pig_slope_Nm_per_rad
    metrics:
      - ${paths.metrics_dir}/${paths.files.summary}/${paths.files.simulate_metrics}:
          cache: false

  reproduce:
    matrix:
      hypothesis: ${hypotheses}
    cmd: stages/python stages/reproduce.py dataset=${dataset} hypothesis=${item.hypothesis}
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
      - src/toothpbd/experiments/contour_fit.py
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
      - src/toothpbd/pipeline/provenance.py
      - src/toothpbd/pipeline/reproduce.py
      - src/toothpbd/pipeline/runtime.py
      - src/toothpbd/pipeline/summary.py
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
      - src/toothpbd/world/rig_batch.py
      - src/toothpbd/world/robot.py
      - src/toothpbd/world/robot_batch.py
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
      - ${paths.metrics_dir}/${paths.files.fce}/${item.hypothesis}.json
    metrics:
      - ${paths.metrics_dir}/${paths.files.summary}/${paths.files.fce}/${item.hypothesis}.json:
          cache: false

  robustness:
    matrix:
      hypothesis: ${hypotheses}
    cmd: stages/python stages/robustness.py dataset=${dataset} hypothesis=${item.hypothesis}
    deps:
      - ${paths.models_dir}
      - stages/robustness.py
      - src/toothpbd/__init__.py
      - src/toothpbd/errors.py
      - src/toothpbd/io.py
      - src/toothpbd/analysis
      - src/toothpbd/config
      - src/toothpbd/data
      - src/toothpbd/experiments/__init__.py
      - src/toothpbd/experiments/control_node.py
      - src/toothpbd/experiments/contour_fit.py
      - src/toothpbd/experiments/experiment.py
      - src/toothpbd/experiments/hypothesis.py
      - src/toothpbd/experiments/measures.py
      - src/toothpbd/experiments/params.py
      - src/toothpbd/experiments/planning.py
      - src/toothpbd/experiments/robustness.py
      - src/toothpbd/experiments/stats.py
      - src/toothpbd/experiments/trials.py
      - src/toothpbd/experiments/verdict.py
      - src/toothpbd/learning/__init__.py
      - src/toothpbd/learning/gmr.py
      - src/toothpbd/learning/params.py
      - src/toothpbd/learning/policy.py
      - src/toothpbd/learning/reaction.py
      - src/toothpbd/learning/segments.py
      - src/toothpbd/pipeline/__init__.py
      - src/toothpbd/pipeline/paths.py
      - src/toothpbd/pipeline/provenance.py
      - src/toothpbd/pipeline/reproduce.py
      - src/toothpbd/pipeline/robustness.py
      - src/toothpbd/pipeline/runtime.py
      - src/toothpbd/pipeline/summary.py
      - src/toothpbd/reporting/__init__.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/reporting/params.py
      - src/toothpbd/reporting/robustness.py
      - src/toothpbd/reporting/views.py
      - src/toothpbd/simulation/__init__.py
      - src/toothpbd/simulation/params.py
      - src/toothpbd/simulation/stability.py
      - src/toothpbd/world/__init__.py
      - src/toothpbd/world/demonstrator.py
      - src/toothpbd/world/params.py
      - src/toothpbd/world/recorder.py
      - src/toothpbd/world/rig.py
      - src/toothpbd/world/rig_batch.py
      - src/toothpbd/world/robot.py
      - src/toothpbd/world/robot_batch.py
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
          - plan
          - robustness
      - conf/hypothesis/${item.hypothesis}.yaml:
      - conf/rig/default.yaml:
      - conf/demonstrator/default.yaml:
    outs:
      - ${paths.processed_dir}/${paths.files.robustness}/${item.hypothesis}
    metrics:
      - ${paths.metrics_dir}/${paths.files.summary}/${paths.files.robustness}/${item.hypothesis}.json:
          cache: false

  report:
    cmd: stages/python stages/report.py dataset=${dataset}
    deps:
      - ${paths.metrics_dir}/${paths.files.fce}
      - ${paths.processed_dir}/${paths.files.fce}
      - ${paths.processed_dir}/${paths.files.robustness}
      - ${paths.calibration}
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
      - src/toothpbd/pipeline/summary.py
      - src/toothpbd/reporting/__init__.py
      - src/toothpbd/reporting/decimate.py
      - src/toothpbd/reporting/demo_record.py
      - src/toothpbd/reporting/figures.py
      - src/toothpbd/reporting/indexes.py
      - src/toothpbd/reporting/page.py
      - src/toothpbd/reporting/params.py
      - src/toothpbd/reporting/report.py
      - src/toothpbd/reporting/report_html.py
      - src/toothpbd/reporting/robustness.py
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
      - ${paths.reports_dir}
    plots:
      - ${paths.metrics_dir}/${paths.files.summary}/${paths.files.fce}_rates.csv:
          cache: false
          template: bar_horizontal
          x: rate
          y: hypothesis_arm
          title: FCE - rate of trials meeting the criterion, per hypothesis and arm
          x_label: rate
          y_label: hypothesis / arm

# `dvc plots show` / `dvc plots diff <rev>`: the figures of every stage (PNG), and
# the data series of the summary (CSV, rendered by DVC's own templates).
plots:
  - ${paths.plots_dir}/demonstrate
  - ${paths.plots_dir}/transform
  - ${paths.plots_dir}/learn
  - ${paths.plots_dir}/simulate
  - ${paths.reports_dir}/${paths.files.report_figures}
  - tracking:
      title: Tracking of the reference, simulation trial 0 (Fig 8-1, 8-3)
      template: linear
      x: t_s
      y:
        ${paths.metrics_dir}/${paths.files.summary}/simulate_tracking.csv:
          - pig_reference_rad
          - pig_angle_rad
          - plastic_reference_rad
          - plastic_angle_rad
      x_label: t [s]
      y_label: angle [rad] (+ lingual)
  - slope_per_primitive:
      title: Lingual T_x-angle slope per primitive, demonstrations and simulation (Fig 5-1)
      template: linear
      x: primitive
      y:
        ${paths.metrics_dir}/${paths.files.summary}/transform_slope.csv:
          - pig_tx_slope_Nm_per_rad
          - plastic_tx_slope_Nm_per_rad
        ${paths.metrics_dir}/${paths.files.summary}/simulate_slope.csv:
          - pig_slope_Nm_per_rad
          - plastic_slope_Nm_per_rad
      x_label: lingual primitive
      y_label: T_x-angle slope [Nm/rad]
