# An evaluation in 8 parts, one pod per completion index, each into /results/eval/shard-I of the
# shared volume (the index is 0-based, a part 1-based). A failed index is retried twice on its
# own, resuming from its episodes.jsonl, then listed in the Job's status.failedIndexes. Once the
# Job is complete, eval-merge-job.yaml joins the parts:
#   kubectl apply -f deploy/kubernetes/eval-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/reorient-eval
#   kubectl apply -f deploy/kubernetes/eval-merge-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: reorient-eval
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: eval
          image: reorient:latest
          command: ["sh", "-c"]
          args:
            - >-
              reorient eval --tasks 120 --seeds 3 --seed-base 100000 --threads 2
              --shard $((JOB_COMPLETION_INDEX + 1))/8
              --out /results/eval/shard-$((JOB_COMPLETION_INDEX + 1))
          resources:
            requests: { cpu: "2", memory: 4Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: reorient-results }
