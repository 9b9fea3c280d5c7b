# The paper's whole study as a Kubernetes Indexed Job: 16 pods, each running
# its own share of the grid (fleet reads JOB_COMPLETION_INDEX, which
# Kubernetes sets, and FLEET_SHARDS, which must equal `completions`: a pod
# whose index is FLEET_SHARDS or more is refused, and a FLEET_SHARDS above
# `completions` leaves shards unrun, which `fleet report` then names and
# fails on), all writing to one shared volume, each to its own records file.
#
#   # the image: the binary for older systems (glibc 2.28) on Debian 12,
#   # built by podman or docker (examples/k8s/Containerfile says how)
#   bash examples/k8s/image.sh fleet:0.1.0
#   podman push fleet:0.1.0 REGISTRY/fleet:0.1.0   # and name it below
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
          # The image examples/k8s/image.sh builds (pushed to a registry
          # the cluster pulls from: name it here).
          image: fleet:0.1.0
          command: ["/usr/local/bin/fleet", "sweep", "--preset", "paper", "--out", "/results/paper", "--shard", "auto", "--jobs", "4"]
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
