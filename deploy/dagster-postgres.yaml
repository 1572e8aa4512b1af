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
run_coordinator:
  module: dagster.core.run_coordinator
  class: QueuedRunCoordinator
  config:
    max_concurrent_runs: 4          # each run uses the multiprocess executor (2 steps at a time)
    tag_concurrency_limits:
      - key: dexbev/kind
        value: training
        limit: 1                     # one training run at a time per deployment
run_monitoring:                      # see deploy/dagster.yaml; set max_resume_run_attempts where the launcher can resume
  enabled: true
  start_timeout_seconds: 180
  max_runtime_seconds: 43200
telemetry:
  enabled: false
