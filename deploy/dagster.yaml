# The project's local instance: copy to $DAGSTER_HOME/dagster.yaml (`make demo` does it for .dagster_home/).
# SQLite storage (the default), no telemetry from an offline machine, a run queue sized for 2 cores, and run
# monitoring on.
#
# Run monitoring fails runs that never start and runs over max_runtime_seconds. A run whose worker is
# killed outright (SIGKILL, the OOM killer) is only detected by launchers that can check a worker's
# health (k8s, docker, ECS); with the default launcher the project's `dead_runs` sensor marks such a
# run failed once its processes are gone (workflows/sensors.py).
telemetry:
  enabled: false
concurrency:
  runs:
    # 2 cores: two runs at a time (each run's multiprocess executor runs 2 steps; an evaluation runs 2 workers).
    # Automation used to start every evaluation partition at once. Runs past the limit wait in the queue.
    max_concurrent_runs: 2
    tag_concurrency_limits:
      # One run per experiment at a time, for runs that carry the tag (the nightly schedule's re-evaluations).
      - key: dexbev/experiment
        value: {applyLimitPerUniqueValue: true}
        limit: 1
  # No pool limit here: a run killed outright (SIGKILL, OOM) keeps its pool slots until a daemon's run monitoring
  # frees them, and `scripts/result_runs.sh` runs without a daemon, so its rerun would wait forever. The experiments'
  # pools (`experiment/<name>`) are limited in deploy/dagster-postgres.yaml, where a daemon runs.
run_monitoring:
  enabled: true
  start_timeout_seconds: 180       # a run still STARTING after this is failed
  max_runtime_seconds: 43200       # 12 h: longer than any training run of this project on a CPU
  poll_interval_seconds: 30
