# Prometheus for a dtfcn deployment: both services' /metrics, and the
# alert rules beside this file. Targets are the docker-compose service names
# (deploy/docker-compose.yml); on Kubernetes use the pod annotations in
# deploy/k8s/ with kubernetes_sd_configs instead of static_configs.
global:
  scrape_interval: 15s
  evaluation_interval: 15s

rule_files:
  - alerts.yml

scrape_configs:
  - job_name: dtfcn-server
    static_configs:
      - targets: ["dtfcn-server:9090"]
  - job_name: dtfcn-trainer
    static_configs:
      - targets: ["dtfcn-trainer:9091"]
