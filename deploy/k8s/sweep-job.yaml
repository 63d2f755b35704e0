# The sltune sweep (docs/tradeoffs.md) as a Kubernetes Indexed Job: N pods,
# pod i runs slice i/N of the built-in plan with a private sltuned of its own
# (nothing else listens in the pod), and writes its results to a shared volume.
# Slices hold whole sessions (session g belongs to slice g % N), so the pods
# never train the same session twice. When every pod has completed:
#
#   kubectl apply -f deploy/k8s/sweep-job.yaml
#   kubectl wait --for=condition=complete job/sltune-sweep --timeout=2h
#   kubectl apply -f deploy/k8s/sweep-merge.yaml     # or run the merge by hand:
#   sltune sweep merge /results/slice-* -o /results/merged.json
#   sltune sweep report /results/merged.json --doc docs/tradeoffs.md --figures docs/tradeoffs
#
# Image: deploy/docker/Dockerfile (Debian 12 with /usr/bin/sltune and
# /usr/bin/sltuned), pushed where the cluster can pull it; set `image` below.
# The volume: any ReadWriteMany claim (NFS, CephFS, ...) named sltune-sweep.
# N: change `completions`, `parallelism` and SWEEP_SLICES together.
# A pod that fails is retried (backoffLimit counts the failures of all pods
# together) and resumes: points whose result file exists are skipped.
# Validated offline against the Job API, not run on a cluster: README.md here.
apiVersion: batch/v1
kind: Job
metadata:
  name: sltune-sweep
  labels: {app: sltune-sweep}
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 8   # 2 retries per index (backoffLimitPerIndex needs Kubernetes 1.29)
  template:
    metadata:
      labels: {app: sltune-sweep}
    spec:
      restartPolicy: Never
      securityContext:   # numeric: the image's USER is a name, which runAsNonRoot cannot verify
        runAsNonRoot: true
        runAsUser: 65534   # nobody: the sweep needs no account of its own
        runAsGroup: 65534
        fsGroup: 65534     # the results volume is writable by that group
      containers:
        - name: sweep
          image: sltune:latest
          env:
            - name: SWEEP_SLICES
              value: "4"
            - name: SWEEP_PARALLEL   # sessions at once in this pod: one per core
              value: "2"
          command: ["/bin/sh", "-c"]
          # JOB_COMPLETION_INDEX is set by Kubernetes for Indexed Jobs (0 .. completions-1).
          args:
            - >-
              exec sltune sweep run
              --slice "${JOB_COMPLETION_INDEX}/${SWEEP_SLICES}"
              --parallel "${SWEEP_PARALLEL}"
              --out "/results/slice-${JOB_COMPLETION_INDEX}"
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {cpu: "2", memory: 4Gi}
          volumeMounts:
            - {name: results, mountPath: /results}
            - {name: tmp, mountPath: /tmp}   # the private daemon's socket and state
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: sltune-sweep}
        - name: tmp
          emptyDir: {}
