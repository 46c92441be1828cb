# Shared storage every pod mounts at /storage: the runs, their checkpoints and the results.
# ReadWriteMany (NFS, CephFS, Filestore, EFS ...): a run resumed on another node reads the
# checkpoint its lost node wrote.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: soccer-storage
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 50Gi
