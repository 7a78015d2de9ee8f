# prometheus-adapter rule that turns dtfcn_active_streams into the per-pod
# custom metric the server's HorizontalPodAutoscaler reads.
apiVersion: v1
kind: ConfigMap
metadata:
  name: prometheus-adapter-dtfcn
data:
  config.yaml: |
    rules:
      - seriesQuery: 'dtfcn_active_streams{namespace!="",pod!=""}'
        resources:
          overrides:
            namespace: {resource: namespace}
            pod: {resource: pod}
        name:
          matches: dtfcn_active_streams
          as: dtfcn_active_streams
        metricsQuery: 'max by (<<.GroupBy>>) (<<.Series>>{<<.LabelMatchers>>})'
