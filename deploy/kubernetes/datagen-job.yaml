# A data set in 8 parts, one pod per completion index, into one directory of the shared volume
# (a shard is written under a temporary name and renamed, the index under a lock). The index
# is 0-based, a part 1-based. A failed index is retried twice on its own (finished shards are
# kept), then listed in the Job's status.failedIndexes.
#   kubectl apply -f deploy/kubernetes/results-volume.yaml -f deploy/kubernetes/datagen-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: reorient-datagen
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: datagen
          image: reorient:latest
          command: ["sh", "-c"]
          args:
            - >-
              reorient datagen --scenes 2560 --out /results/data --threads 2
              --shard $((JOB_COMPLETION_INDEX + 1))/8
          resources:
            requests: { cpu: "2", memory: 2Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: reorient-results }
