# Shared storage every pod mounts at /storage: the runs, their checkpoints, leases and results.
# ReadWriteMany, so that a run resumed on another node reads the checkpoint its lost node wrote
# and every node sees every run's lease. A cluster's default class is usually single-writer
# (the claim then stays Pending): name a ReadWriteMany class of yours here (NFS, CephFS,
# Filestore, EFS, Azure Files ...), e.g.
#   sed -i 's/storageClassName: .*/storageClassName: efs-sc/' deploy/kubernetes/storage.yaml
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: soccer-storage
spec:
  storageClassName: soccer-rwx   # the parameter: your cluster's ReadWriteMany storage class
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 50Gi
