# A long-lived Ray cluster for sweeps and fleets (KubeRay's RayCluster). Submit work with
#   ray job submit --address http://soccer-head-svc:8265 -- soccer-cluster sweep ...
# or use the RayJobs beside this file, which bring their own cluster.
# First the cluster's Ray token, as a Secret every pod reads (never committed; docs/cluster.md):
#   soccer-cluster token --secret soccer-ray-token | kubectl apply -f -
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
        containers:
          - name: ray-head
            image: soccer-rl:0.1.0
            env: &ray-token
              # Ray 2.61's token authentication: one token for every node and driver, from the
              # Secret of ray-token.yaml (soccer-cluster token --secret soccer-ray-token)
              - {name: RAY_AUTH_MODE, value: token}
              - name: RAY_AUTH_TOKEN
                valueFrom: {secretKeyRef: {name: soccer-ray-token, key: auth_token}}
            resources:
              requests: {cpu: "1", memory: 4Gi}
              limits: {cpu: "1", memory: 4Gi}
            ports:
              - {containerPort: 6379, name: gcs}
              - {containerPort: 8265, name: dashboard}
              - {containerPort: 10001, name: client}
            volumeMounts:
              - {name: storage, mountPath: /storage}
        volumes:
          - name: storage
            persistentVolumeClaim: {claimName: soccer-storage}
  workerGroupSpecs:
    # sweep runs (2 CPUs a run) and env servers (--server-resource fleet)
    - groupName: workers
      replicas: 4
      minReplicas: 1
      maxReplicas: 16
      rayStartParams:
        num-cpus: "2"
        resources: '"{\"fleet\": 1}"'
      template:
        spec:
          containers:
            - name: ray-worker
              image: soccer-rl:0.1.0
              env: *ray-token
              resources:
                requests: {cpu: "2", memory: 8Gi}
                limits: {cpu: "2", memory: 8Gi}
              ports:
                - {containerPort: 50051, name: env-server}
              volumeMounts:
                - {name: storage, mountPath: /storage}
          volumes:
            - name: storage
              persistentVolumeClaim: {claimName: soccer-storage}
    # the fleet's learner (--trainer-resource learner), a GPU node where there is one
    - groupName: learner
      replicas: 1
      minReplicas: 0
      maxReplicas: 1
      rayStartParams:
        num-cpus: "2"
        resources: '"{\"learner\": 1}"'
      template:
        spec:
          containers:
            - name: ray-worker
              image: soccer-rl:0.1.0
              env: *ray-token
              resources:
                requests: {cpu: "2", memory: 8Gi}
                limits: {cpu: "2", memory: 8Gi}
              volumeMounts:
                - {name: storage, mountPath: /storage}
          volumes:
            - name: storage
              persistentVolumeClaim: {claimName: soccer-storage}
