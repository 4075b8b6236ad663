# Joins the 8 parts of eval-job.yaml into /results/eval/all: the tables and plots of the whole
# run (`reorient eval --merge` runs nothing and refuses a missing, doubled or unfinished part).
apiVersion: batch/v1
kind: Job
metadata:
  name: reorient-eval-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: reorient:latest
          command: ["sh", "-c"]
          args:
            - >-
              reorient eval --merge $(seq -s, -f /results/eval/shard-%g 1 8)
              --out /results/eval/all
          resources:
            requests: { cpu: "1", memory: 1Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: reorient-results }
