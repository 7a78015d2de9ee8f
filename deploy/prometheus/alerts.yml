# Alerts over the series dtfcn-server and dtfcn-trainer export (see
# server/common/metrics.cc and server/trainer/job_manager.cc). Unit tests:
# alerts_test.yml (promtool test rules).
groups:
  - name: dtfcn-server
    rules:
      - alert: DtfcnServerDown
        expr: up{job="dtfcn-server"} == 0
        for: 1m
        labels: {severity: page}
        annotations:
          summary: "dtfcn-server {{ $labels.instance }} is not answering scrapes"
      - alert: DtfcnNoModelReady
        # dtfcn_ready has one series per server from its first scrape (an
        # empty repository exports no dtfcn_loaded_versions series at all).
        expr: dtfcn_ready{job="dtfcn-server"} == 0
        for: 5m
        labels: {severity: page}
        annotations:
          summary: "dtfcn-server {{ $labels.instance }} has no model version ready (health is NOT_SERVING)"
      - alert: DtfcnServerErrors
        # Failures that are the server's, not the caller's (bad input is INVALID_ARGUMENT/NOT_FOUND).
        expr: |
          sum by (instance) (rate(dtfcn_requests_total{code=~"INTERNAL|UNKNOWN|UNAVAILABLE|DEADLINE_EXCEEDED|RESOURCE_EXHAUSTED|DATA_LOSS"}[5m]))
            / sum by (instance) (rate(dtfcn_requests_total[5m])) > 0.05
        for: 5m
        labels: {severity: page}
        annotations:
          summary: "more than 5% of calls to {{ $labels.instance }} fail on the server's side"
      - alert: DtfcnSegmentLatencyHigh
        expr: |
          histogram_quantile(0.99, sum by (instance, le) (rate(dtfcn_request_duration_seconds_bucket{method="Segment"}[5m]))) > 0.5
        for: 10m
        labels: {severity: ticket}
        annotations:
          summary: "Segment p99 latency on {{ $labels.instance }} is above 0.5 s"
      - alert: DtfcnStreamLabelsLate
        # Beyond the model's lookahead; live capture wants them within 50 ms.
        expr: |
          histogram_quantile(0.99, sum by (instance, le) (rate(dtfcn_stream_final_label_delay_seconds_bucket[5m]))) > 0.05
        for: 5m
        labels: {severity: page}
        annotations:
          summary: "final stream labels on {{ $labels.instance }} arrive more than 50 ms late (p99)"
      - alert: DtfcnUnknownMotionHigh
        # The input has drifted from the training data: over 30 min, 3x the share
        # of frames labelled unknown that the version flagged on its own held-out
        # folds (its card's cross_validation.novelty.unknown_fraction), and at
        # least 1 %; only with 10000 checked frames or more in the window (83 s
        # at 120 Hz). Frames of calls with disable_unknown are not checked.
        expr: |
          (
            sum by (instance, model, version) (increase(dtfcn_unknown_frames_total[30m]))
              / sum by (instance, model, version) (increase(dtfcn_novelty_checked_frames_total[30m]))
          )
            > on (instance, model, version)
          clamp_min(3 * max by (instance, model, version) (dtfcn_model_heldout_unknown_fraction), 0.01)
            and on (instance, model, version)
          sum by (instance, model, version) (increase(dtfcn_novelty_checked_frames_total[30m])) >= 10000
        for: 10m
        labels: {severity: ticket}
        annotations:
          summary: "{{ $value | humanizePercentage }} of the frames {{ $labels.model }} version {{ $labels.version }} labelled on {{ $labels.instance }} in 30 min are unknown motion, over 3x its held-out share"
      - alert: DtfcnModelLoadFailures
        expr: increase(dtfcn_model_loads_total{result="failure"}[15m]) > 0
        labels: {severity: ticket}
        annotations:
          summary: "{{ $labels.instance }} failed to load a version of {{ $labels.model }}; the previous one keeps serving"
      - alert: DtfcnStreamWakeLost
        # The idle check (every 250 ms) found a stream whose input no step had
        # taken since the last check: a lost wake-up, or a scheduler that far
        # behind. The stream went on; labels came up to 250 ms late.
        expr: increase(dtfcn_stream_idle_rescues_total[15m]) > 0
        labels: {severity: ticket}
        annotations:
          summary: "{{ $labels.instance }}: a stream waited a whole idle check (250 ms) for its step"
  - name: dtfcn-trainer
    rules:
      - alert: DtfcnTrainerDown
        expr: up{job="dtfcn-trainer"} == 0
        for: 5m
        labels: {severity: ticket}
        annotations:
          summary: "dtfcn-trainer {{ $labels.instance }} is not answering scrapes"
      - alert: DtfcnTrainingJobsFailing
        expr: increase(dtfcn_trainer_jobs_finished_total{state="FAILED"}[1h]) > 0
        labels: {severity: ticket}
        annotations:
          summary: "a training job failed on {{ $labels.instance }} in the last hour"
