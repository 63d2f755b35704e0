# After job/sltune-sweep has completed: merge its slices (refused unless they
# are disjoint, complete and of one plan) and write the report next to them.
#   kubectl apply -f deploy/k8s/sweep-merge.yaml && kubectl logs -f job/sltune-sweep-merge
# Validated offline against the Job API, not run on a cluster: README.md here.
apiVersion: batch/v1
kind: Job
metadata:
  name: sltune-sweep-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      securityContext:   # the sweep's pods' user: the slices are its files
        runAsNonRoot: true
        runAsUser: 65534
        runAsGroup: 65534
        fsGroup: 65534
      containers:
        - name: merge
          image: sltune:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              sltune sweep merge /results/slice-* -o /results/merged.json &&
              sltune sweep report /results/merged.json --doc /results/tradeoffs.md --figures /results/tradeoffs
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: sltune-sweep}
