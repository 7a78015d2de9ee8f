# One-host stack: dtfcn-server, dtfcn-trainer, Prometheus (with the alert
# rules) and Grafana (with the dtfcn dashboard).
#   docker build -t dtfcn:latest . && docker compose -f deploy/docker-compose.yml up
# Models land in the "models" volume; put datasets into the "datasets" volume
# (or upload them with UploadDataset).
services:
  dtfcn-server:
    image: dtfcn:latest
    command: [--model_repository=/models, --host=0.0.0.0, --port=8500, --metrics_port=9090, --drain_seconds=20]
    ports: ["8500:8500", "9090:9090"]
    volumes: [models:/models]
    stop_grace_period: 30s
  dtfcn-trainer:
    image: dtfcn:latest
    entrypoint: [dtfcn-trainer]
    command: [--data_root=/datasets, --model_repository=/models, --state_dir=/state, --host=0.0.0.0, --port=8501,
              --metrics_port=9091]
    ports: ["8501:8501", "9091:9091"]
    volumes: [models:/models, datasets:/datasets, trainer-state:/state]
    stop_grace_period: 60s
  prometheus:
    image: prom/prometheus:v2.42.0
    command: [--config.file=/etc/prometheus/prometheus.yml]
    ports: ["9095:9090"]
    volumes: [./prometheus:/etc/prometheus:ro]
  grafana:
    image: grafana/grafana:9.5.2
    ports: ["3000:3000"]
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dtfcn-dashboard.json:/var/lib/grafana/dashboards/dtfcn-dashboard.json:ro
volumes:
  models: {}
  datasets: {}
  trainer-state: {}
