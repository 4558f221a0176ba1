# The data directory: SQLite job store, token store, audit log, uploads,
# received DICOM series and artifacts. ReadWriteOnce: one pod (SQLite).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: fracrecond-data
  labels: {app.kubernetes.io/name: fracrecond}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 100Gi
