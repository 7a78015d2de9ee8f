apiVersion: 1
providers:
  - name: dtfcn
    folder: dtfcn
    type: file
    options:
      path: /var/lib/grafana/dashboards
