# dtfcn-server: stateless replicas over the shared model repository. Each
# pod polls the repository and hot-loads new versions by itself.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: dtfcn-server
  labels: {app: dtfcn-server}
spec:
  replicas: 2
  selector:
    matchLabels: {app: dtfcn-server}
  template:
    metadata:
      labels: {app: dtfcn-server}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9090"
    spec:
      # Longer than --drain_seconds: running calls finish, open streams end UNAVAILABLE, then exit 0.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: dtfcn-server
          image: dtfcn:latest
          args:
            - --model_repository=/models
            - --host=0.0.0.0
            - --port=8500
            - --metrics_port=9090
            - --drain_seconds=20
            - --inference_threads=2
            - --intra_op_threads=1
          ports:
            - {name: grpc, containerPort: 8500}
            - {name: metrics, containerPort: 9090}
          # Ready only when a model is loaded and the server is not draining
          # (health of dtfcn.v1.Segmenter); alive ("") while the process runs,
          # model or not, so an empty repository never restarts the pod.
          startupProbe:
            grpc: {port: 8500}
            periodSeconds: 2
            failureThreshold: 60
          readinessProbe:
            grpc: {port: 8500, service: dtfcn.v1.Segmenter}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 8500}
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {memory: 4Gi}
          volumeMounts:
            - {name: models, mountPath: /models, readOnly: true}
      volumes:
        - name: models
          persistentVolumeClaim: {claimName: dtfcn-models, readOnly: true}
---
# Headless: clients resolve every pod and balance calls themselves
# (gRPC's round_robin), since one HTTP/2 connection would pin a client to one pod.
apiVersion: v1
kind: Service
metadata:
  name: dtfcn-server
spec:
  clusterIP: None
  selector: {app: dtfcn-server}
  ports:
    - {name: grpc, port: 8500, targetPort: grpc}
    - {name: metrics, port: 9090, targetPort: metrics}
---
# Scale on live capture sessions per pod (dtfcn_active_streams, exposed to
# the HPA by prometheus-adapter, see prometheus-adapter.yaml).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: dtfcn-server
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: dtfcn-server}
  minReplicas: 2
  maxReplicas: 20
  metrics:
    - type: Pods
      pods:
        metric: {name: dtfcn_active_streams}
        target: {type: AverageValue, averageValue: "500"}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: dtfcn-server
spec:
  minAvailable: 1
  selector:
    matchLabels: {app: dtfcn-server}
