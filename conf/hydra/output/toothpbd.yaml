# @package hydra
# Where Hydra writes (selected in conf/config.yaml: `override hydra/output: toothpbd`).
# This lives in a group file, not in conf/config.yaml, because `dvc exp run -S`
# rewrites conf/config.yaml through OmegaConf, which cannot resolve ${now:...}.
#
# A single run (every `dvc repro` stage) runs in place (and, with `hydra:` of
# conf/config.yaml, writes no .hydra/ directory and changes no directory).
run:
  dir: .
# A sweep (-m) writes each job under its own directory, never over DVC's outputs.
sweep:
  dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
