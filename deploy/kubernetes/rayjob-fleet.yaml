# One paper-preset run whose worlds are on four env servers of the workers group; the trainer
# on the learner group's node. A lost server is brought back and the run resumed from its
# checkpoint (docs/cluster.md).
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: soccer-fleet
spec:
  clusterSelector:
    ray.io/cluster: soccer
  submissionMode: K8sJobMode
  entrypoint: >-
    soccer-cluster fleet --address auto --bin-dir /opt/soccer/bin
    --config /opt/soccer/configs/paper/tshct.toml --seed 0 --out /storage/paper/tshct_seed0
    --servers 4 --server-resource fleet --port 50051
    --trainer-resource learner --trainer-cpus 2 --max-restarts 10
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
