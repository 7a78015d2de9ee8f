# dtfcn-trainer: one replica (its SQLite job store has one writer), recreated
# rather than rolled, so two never share the store. A killed pod's running
# job resumes from its checkpoints in the new one.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: dtfcn-trainer
  labels: {app: dtfcn-trainer}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app: dtfcn-trainer}
  template:
    metadata:
      labels: {app: dtfcn-trainer}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9091"
    spec:
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        fsGroup: 10001
      containers:
        - name: dtfcn-trainer
          image: dtfcn:latest
          command: [dtfcn-trainer]
          args:
            - --data_root=/datasets
            - --model_repository=/models
            - --state_dir=/state
            - --host=0.0.0.0
            - --port=8501
            - --metrics_port=9091
            - --threads=4
            - --auth_token_file=/secrets/token
          ports:
            - {name: grpc, containerPort: 8501}
            - {name: metrics, containerPort: 9091}
          readinessProbe:
            grpc: {port: 8501, service: dtfcn.v1.Trainer}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 8501}
            periodSeconds: 10
          resources:
            requests: {cpu: "4", memory: 4Gi}
            limits: {memory: 8Gi}
          volumeMounts:
            - {name: datasets, mountPath: /datasets}
            - {name: models, mountPath: /models}
            - {name: state, mountPath: /state}
            - {name: token, mountPath: /secrets, readOnly: true}
      volumes:
        - name: datasets
          persistentVolumeClaim: {claimName: dtfcn-datasets}
        - name: models
          persistentVolumeClaim: {claimName: dtfcn-models}
        - name: state
          persistentVolumeClaim: {claimName: dtfcn-trainer-state}
        - name: token
          secret: {secretName: dtfcn-trainer-token}
---
apiVersion: v1
kind: Service
metadata:
  name: dtfcn-trainer
spec:
  selector: {app: dtfcn-trainer}
  ports:
    - {name: grpc, port: 8501, targetPort: grpc}
    - {name: metrics, port: 9091, targetPort: metrics}
