# Run config for DEXBEV_EXECUTOR=celery (dagster-celery's celery_executor): each step becomes a Celery
# task on a worker started with `dagster-celery worker start -A dagster_celery.app -q dexbev`.
# Install `dagster-celery` on the webserver, the daemon and every worker; all need the same storage root.
execution:
  config:
    broker: {env: CELERY_BROKER_URL}       # e.g. pyamqp://guest@rabbitmq:5672//
    backend: {env: CELERY_RESULT_BACKEND}  # e.g. rpc://
    include: [workflows.definitions]
    config_source:
      task_default_queue: dexbev
      worker_prefetch_multiplier: 1        # steps are long (minutes): no prefetching
