# The storage every part reads and writes: the data set, the evaluation's parts and the merged
# run. ReadWriteMany, so parts on several nodes share it (an NFS- or CephFS-backed class).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: reorient-results
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 20Gi
