# A shared deployment's instance: copy to $DAGSTER_HOME/dagster.yaml. Runs, event logs, schedules
# and dynamic partitions go to Postgres (the SQLite default locks under concurrent runs).
# Needs the `dagster-postgres` package (in requirements.lock) and a reachable server.
storage:
  postgres:
    postgres_db:
      hostname: {env: DAGSTER_PG_HOST}
      port: {env: DAGSTER_PG_PORT}
      username: {env: DAGSTER_PG_USER}
      password: {env: DAGSTER_PG_PASSWORD}
      db_name: {env: DAGSTER_PG_DB}
      # SQLAlchemy 2.1 maps plain `postgresql://` to psycopg 3; dagster-postgres installs psycopg2.
      scheme: postgresql+psycopg2
concurrency:
  runs:
    # Size to the workers' cores: each run's multiprocess executor runs 2 steps, an evaluation 2 workers.
    max_concurrent_runs: 4
    tag_concurrency_limits:
      # One run per experiment at a time, for runs that carry the tag (the nightly schedule's re-evaluations).
      - key: dexbev/experiment
        value: {applyLimitPerUniqueValue: true}
        limit: 1
  pools:
    # Automation and the UI put several experiments' assets in one run, so a run tag cannot name one experiment.
    # Each experiment's training and evaluation assets share a pool (`experiment/<name>`, assets/training_run.py):
    # one step of an experiment at a time across all runs (pool slots need this storage: Postgres has them).
    default_limit: 1
run_monitoring:                      # see deploy/dagster.yaml; set max_resume_run_attempts where the launcher can resume
  enabled: true
  free_slots_after_run_end_seconds: 300   # the pool slots of a run that died holding them
  start_timeout_seconds: 180
  max_runtime_seconds: 43200
telemetry:
  enabled: false
