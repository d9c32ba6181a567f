# Logging of the stages (selected in conf/config.yaml: `override hydra/job_logging: toothpbd`):
# plain lines on stdout. A stage logs one line when it succeeds (what it wrote and its
# key numbers, logger `toothpbd`); libraries log only warnings (scipy's shgo under
# Boschloo's test logs at INFO).
version: 1
formatters:
  simple:
    format: '%(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stdout
root:
  level: WARNING
  handlers: [console]
loggers:
  toothpbd:
    level: INFO
disable_existing_loggers: false
