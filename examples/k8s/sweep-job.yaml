# The paper's whole study as a Kubernetes Indexed Job: 16 pods, each running
# its own share of the grid (fleet reads JOB_COMPLETION_INDEX, which
# Kubernetes sets, and FLEET_SHARDS, which must equal `completions`), all
# writing to one shared volume, each to its own records file.
#
#   kubectl apply -f examples/k8s/sweep-job.yaml
#   # afterwards, on the volume: fleet report /results/paper
apiVersion: batch/v1
kind: Job
metadata:
  name: fleet-paper
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimit: 4
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: sweep
          # An image with the fleet binary on its PATH (build it from this
          # repository: cargo build --release).
          image: fleet:latest
          command: ["fleet", "sweep", "--preset", "paper", "--out", "/results/paper", "--shard", "auto", "--jobs", "4"]
          env:
            - name: FLEET_SHARDS
              value: "16"
          resources:
            requests:
              cpu: "4"
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: fleet-results
