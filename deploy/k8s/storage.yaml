# Shared storage. The model repository and the datasets are read by many
# pods and written by the trainer, so they need a ReadWriteMany class (NFS,
# CephFS, EFS, Filestore...). The trainer's SQLite job store wants a local
# ReadWriteOnce disk: SQLite over network filesystems is not safe.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: dtfcn-models
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 20Gi
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: dtfcn-datasets
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 100Gi
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: dtfcn-trainer-state
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 20Gi
---
# Job folders of cross-validation jobs run as Indexed Jobs (fold-job.yaml).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: dtfcn-jobs
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 20Gi
