# A long-lived Ray cluster for sweeps and fleets (KubeRay's RayCluster); the RayJobs beside this
# file submit onto it (clusterSelector), or submit by hand:
#   ray job submit --address http://soccer-head-svc:8265 -- soccer-cluster sweep ...
# Before it (docs/cluster.md, "Kubernetes"):
#   soccer-cluster token --secret soccer-ray-token | kubectl apply -f -   # the Ray token
#   kubectl apply -f storage.yaml                       # after naming your ReadWriteMany class
# Pods run as the image's user `ray` (uid 1000, gid 100); fsGroup 100 makes the shared volume
# writable to it. Every port a process of the pod listens on is declared.
apiVersion: ray.io/v1
kind: RayCluster
metadata:
  name: soccer
spec:
  rayVersion: "2.61.0"
  headGroupSpec:
    rayStartParams:
      num-cpus: "0"          # the head runs the driver alone: runs and servers go to workers
      dashboard-host: "0.0.0.0"
    template:
      spec:
        securityContext: &pod-security
          runAsUser: 1000
          runAsGroup: 100
          runAsNonRoot: true
          fsGroup: 100
          fsGroupChangePolicy: OnRootMismatch
        containers:
          - name: ray-head
            image: soccer-rl:0.1.0
            env: &ray-token
              # Ray 2.61's token authentication: one token for every node and driver, from the
              # Secret that `soccer-cluster token --secret soccer-ray-token` makes
              - {name: RAY_AUTH_MODE, value: token}
              - name: RAY_AUTH_TOKEN
                valueFrom: {secretKeyRef: {name: soccer-ray-token, key: auth_token}}
            securityContext: &container-security
              allowPrivilegeEscalation: false
              capabilities: {drop: [ALL]}
            resources:
              requests: {cpu: "1", memory: 4Gi}
              limits: {cpu: "1", memory: 4Gi}
            ports:
              - {containerPort: 6379, name: gcs}
              - {containerPort: 8265, name: dashboard}
              - {containerPort: 10001, name: client}
              - {containerPort: 8080, name: metrics}
            volumeMounts:
              - {name: storage, mountPath: /storage}
        volumes:
          - name: storage
            persistentVolumeClaim: {claimName: soccer-storage}
  workerGroupSpecs:
    # sweep runs (2 CPUs a run) and env servers (--server-resource fleet); a fleet's k-th server
    # binds --port + k, and several may share a pod: 50051 to 50054 for rayjob-fleet's four
    - groupName: workers
      replicas: 4
      minReplicas: 1
      maxReplicas: 16
      rayStartParams:
        num-cpus: "2"
        resources: '"{\"fleet\": 1}"'
      template:
        spec:
          securityContext: *pod-security
          containers:
            - name: ray-worker
              image: soccer-rl:0.1.0
              env: *ray-token
              securityContext: *container-security
              resources:
                requests: {cpu: "2", memory: 8Gi}
                limits: {cpu: "2", memory: 8Gi}
              ports:
                - {containerPort: 50051, name: env-server-0}
                - {containerPort: 50052, name: env-server-1}
                - {containerPort: 50053, name: env-server-2}
                - {containerPort: 50054, name: env-server-3}
                - {containerPort: 8080, name: metrics}
              volumeMounts:
                - {name: storage, mountPath: /storage}
          volumes:
            - name: storage
              persistentVolumeClaim: {claimName: soccer-storage}
    # the fleet's learner on CPUs (--trainer-resource learner)
    - groupName: learner
      replicas: 1
      minReplicas: 0
      maxReplicas: 1
      rayStartParams:
        num-cpus: "2"
        resources: '"{\"learner\": 1}"'
      template:
        spec:
          securityContext: *pod-security
          containers:
            - name: ray-worker
              image: soccer-rl:0.1.0
              env: *ray-token
              securityContext: *container-security
              resources:
                requests: {cpu: "2", memory: 8Gi}
                limits: {cpu: "2", memory: 8Gi}
              ports:
                - {containerPort: 8080, name: metrics}
              volumeMounts:
                - {name: storage, mountPath: /storage}
          volumes:
            - name: storage
              persistentVolumeClaim: {claimName: soccer-storage}
    # the fleet's learner on a GPU (--trainer-resource learner_gpu --trainer-gpus 1): the CUDA
    # image (Dockerfile with --build-arg CARGO_FEATURES=cuda, docs/cluster.md), UNTESTED here
    # (no GPU and no registry on the project's machines). Scaled from 0: it costs nothing idle.
    - groupName: learner-gpu
      replicas: 0
      minReplicas: 0
      maxReplicas: 1
      rayStartParams:
        num-cpus: "4"
        num-gpus: "1"
        resources: '"{\"learner_gpu\": 1}"'
      template:
        spec:
          securityContext: *pod-security
          tolerations:
            - {key: nvidia.com/gpu, operator: Exists, effect: NoSchedule}
          containers:
            - name: ray-worker
              image: soccer-rl:0.1.0-cuda
              env: *ray-token
              securityContext: *container-security
              resources:
                requests: {cpu: "4", memory: 16Gi, nvidia.com/gpu: "1"}
                limits: {cpu: "4", memory: 16Gi, nvidia.com/gpu: "1"}
              ports:
                - {containerPort: 8080, name: metrics}
              volumeMounts:
                - {name: storage, mountPath: /storage}
          volumes:
            - name: storage
              persistentVolumeClaim: {claimName: soccer-storage}
