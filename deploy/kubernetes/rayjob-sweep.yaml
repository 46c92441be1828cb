# The replication's sweep (configs/replication/*.toml × seeds 0,1,2) on the RayCluster of
# raycluster.yaml; results in /storage/replication/results/ (each seed's tables and
# aggregate/aggregate.md). Resubmitting the job resumes: finished runs are skipped, the others
# continue from their checkpoints.
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: soccer-sweep
spec:
  clusterSelector:
    ray.io/cluster: soccer
  submissionMode: K8sJobMode
  entrypoint: >-
    soccer-cluster sweep --address auto --bin-dir /opt/soccer/bin --repo /opt/soccer
    --configs /opt/soccer/configs/replication/*.toml --seeds 0,1,2
    --storage /storage/replication --cpus-per-run 2 --max-retries 3 --progress-every 60
  runtimeEnvYAML: |
    env_vars:
      RAY_USAGE_STATS_ENABLED: "0"
  # the pod that submits the job talks to the dashboard: it needs the cluster's token too
  submitterPodTemplate:
    spec:
      restartPolicy: Never
      containers:
        - name: ray-job-submitter
          image: soccer-rl:0.1.0
          env:
            - {name: RAY_AUTH_MODE, value: token}
            - name: RAY_AUTH_TOKEN
              valueFrom: {secretKeyRef: {name: soccer-ray-token, key: auth_token}}
