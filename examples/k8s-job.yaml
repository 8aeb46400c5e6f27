# One flexplan job file per pod: a Kubernetes Indexed Job over the job files of a folder.
#
# The volume holds the kits and the job files (paths in a job file are relative to it):
#   /data/jobs/*.yaml   job files (mold:, ply:, optional settings and overrides)
#   /data/molds, /data/plies, ...   whatever the job files point at
# Pod k (JOB_COMPLETION_INDEX = k) runs the k-th job file in sorted order and writes
#   /data/runs/<job name>/<job name>/   the plan's output folder
#   /data/runs/<job name>/manifest.jsonl   its one-line manifest
# Set `completions` to the number of job files (ls /data/jobs/*.yaml | wc -l).
# Collect the results with: cat /data/runs/*/manifest.jsonl
# Needs Kubernetes >= 1.29 for backoffLimitPerIndex and the FailIndex action (GA in 1.33).
apiVersion: batch/v1
kind: Job
metadata:
  name: flexplan-kits
spec:
  completionMode: Indexed
  completions: 5
  parallelism: 2
  backoffLimitPerIndex: 1        # retry an internal error (exit 1) once per job file
  maxFailedIndexes: 5
  activeDeadlineSeconds: 21600   # 6 h for the whole set
  ttlSecondsAfterFinished: 86400
  podFailurePolicy:
    rules:
      # 2 invalid input and 3 no feasible drape are answers, not accidents: no retry
      - action: FailIndex
        onExitCodes: {containerName: flexplan, operator: In, values: [2, 3]}
      # evicted or pre-empted: run the job file again without counting a failure
      - action: Ignore
        onPodConditions: [{type: DisruptionTarget}]
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
        runAsGroup: 1000
        fsGroup: 1000
      containers:
        - name: flexplan
          image: registry.example.com/flexplan:0.1.0
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              set -- /data/jobs/*.yaml
              if [ "$JOB_COMPLETION_INDEX" -ge "$#" ]; then
                echo "index $JOB_COMPLETION_INDEX: only $# job files in /data/jobs" >&2
                exit 2
              fi
              shift "$JOB_COMPLETION_INDEX"
              name=$(basename "$1" .yaml)
              exec flexplan batch "$1" -o "/data/runs/$name" --workers 1
          env:
            - {name: OMP_NUM_THREADS, value: "1"}        # one CPU per pod: no BLAS threads (the default)
            - {name: OPENBLAS_NUM_THREADS, value: "1"}
          resources:
            requests: {cpu: "1", memory: 1Gi}
            limits: {cpu: "1", memory: 2Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /data}
            - {name: tmp, mountPath: /tmp}             # flexplan's temporary files
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: flexplan-data}   # ReadWriteMany across nodes
        - name: tmp
          emptyDir: {}
