# One cross-validation job across pods: an Indexed Job runs fold i in pod i
# (dtfcn-trainer run-fold reads JOB_COMPLETION_INDEX), then a second Job
# aggregates and publishes. Put the job's spec.json (a dtfcn.v1.JobSpec as
# JSON) at /jobs/<name>/spec.json first; replace "example" and the fold count.
# Every unit is idempotent: a retried pod resumes its fold from the
# checkpoints in the job folder, and a finished fold is not trained again.
apiVersion: batch/v1
kind: Job
metadata:
  name: dtfcn-folds-example
spec:
  completionMode: Indexed
  completions: 7
  parallelism: 7
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: fold
          image: dtfcn:latest
          command: [dtfcn-trainer, run-fold]
          args: [--job_dir=/jobs/example, --data_root=/datasets, --threads=2]
          resources:
            requests: {cpu: "2", memory: 2Gi}
          volumeMounts:
            - {name: datasets, mountPath: /datasets, readOnly: true}
            - {name: jobs, mountPath: /jobs}
      volumes:
        - name: datasets
          persistentVolumeClaim: {claimName: dtfcn-datasets}
        - name: jobs
          persistentVolumeClaim: {claimName: dtfcn-jobs}
---
# Start once dtfcn-folds-example has completed (kubectl wait --for=condition=complete job/dtfcn-folds-example).
apiVersion: batch/v1
kind: Job
metadata:
  name: dtfcn-aggregate-example
spec:
  backoffLimit: 3
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: aggregate
          image: dtfcn:latest
          command: [dtfcn-trainer, aggregate]
          args: [--job_dir=/jobs/example, --data_root=/datasets, --model_repository=/models, --threads=2]
          volumeMounts:
            - {name: datasets, mountPath: /datasets, readOnly: true}
            - {name: jobs, mountPath: /jobs}
            - {name: models, mountPath: /models}
      volumes:
        - name: datasets
          persistentVolumeClaim: {claimName: dtfcn-datasets}
        - name: jobs
          persistentVolumeClaim: {claimName: dtfcn-jobs}
        - name: models
          persistentVolumeClaim: {claimName: dtfcn-models}
