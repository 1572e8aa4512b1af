# The project's local instance: copy to $DAGSTER_HOME/dagster.yaml (`make demo` does it for .dagster_home/).
# SQLite storage (the default), no telemetry from an offline machine, and run monitoring on.
#
# Run monitoring fails runs that never start and runs over max_runtime_seconds. A run whose worker is
# killed outright (SIGKILL, the OOM killer) is only detected by launchers that can check a worker's
# health (k8s, docker, ECS); with the default launcher the project's `dead_runs` sensor marks such a
# run failed once its processes are gone (workflows/sensors.py).
telemetry:
  enabled: false
run_monitoring:
  enabled: true
  start_timeout_seconds: 180       # a run still STARTING after this is failed
  max_runtime_seconds: 43200       # 12 h: longer than any training run of this project on a CPU
  poll_interval_seconds: 30
