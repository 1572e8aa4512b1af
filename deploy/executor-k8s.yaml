# Run config for DEXBEV_EXECUTOR=k8s (dagster-k8s's k8s_job_executor): each step is a Kubernetes Job.
# The image must contain this repository with its locked environment; the storage root must be a
# shared volume (or object store) mounted at the same path in every job.
execution:
  config:
    job_namespace: dexbev
    image_pull_policy: IfNotPresent
    env_config_maps: [dexbev-env]          # DEXBEV_STORAGE, WANDB_MODE, DAGSTER_PG_* ...
    volume_mounts:
      - {name: store, mountPath: /data/store}
    volumes:
      - {name: store, persistentVolumeClaim: {claimName: dexbev-store}}
    step_k8s_config:
      container_config:
        resources:
          requests: {cpu: "2", memory: 8Gi}
          limits: {nvidia.com/gpu: 1}      # for training_run steps; drop for data stages
