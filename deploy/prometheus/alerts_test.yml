# promtool test rules alerts_test.yml — every alert fires on the series
# that should fire it, and stays quiet on healthy ones.
rule_files:
  - alerts.yml
evaluation_interval: 1m

tests:
  - name: server down, trainer up
    interval: 1m
    input_series:
      - series: 'up{job="dtfcn-server", instance="s1:9090"}'
        values: '1 1 0 0 0 0'
      - series: 'up{job="dtfcn-trainer", instance="t1:9091"}'
        values: '1 1 1 1 1 1'
    alert_rule_test:
      - eval_time: 2m
        alertname: DtfcnServerDown
        exp_alerts: []
      - eval_time: 4m
        alertname: DtfcnServerDown
        exp_alerts:
          - exp_labels: {severity: page, job: dtfcn-server, instance: "s1:9090"}
            exp_annotations:
              summary: "dtfcn-server s1:9090 is not answering scrapes"
      - eval_time: 5m
        alertname: DtfcnTrainerDown
        exp_alerts: []

  - name: no model ready for five minutes
    interval: 1m
    input_series:
      - series: 'dtfcn_ready{job="dtfcn-server", instance="s1:9090"}'
        values: '0x10'
      - series: 'dtfcn_ready{job="dtfcn-server", instance="s2:9090"}'
        values: '1x10'
    alert_rule_test:
      - eval_time: 6m
        alertname: DtfcnNoModelReady
        exp_alerts:
          - exp_labels: {severity: page, job: dtfcn-server, instance: "s1:9090"}
            exp_annotations:
              summary: "dtfcn-server s1:9090 has no model version ready (health is NOT_SERVING)"

  - name: server-side errors, not bad input
    interval: 1m
    input_series:
      # 100 calls a minute; 10 a minute UNAVAILABLE on s1; 50 a minute INVALID_ARGUMENT on s2.
      - series: 'dtfcn_requests_total{instance="s1:9090", method="Segment", code="OK"}'
        values: '0+90x15'
      - series: 'dtfcn_requests_total{instance="s1:9090", method="Segment", code="UNAVAILABLE"}'
        values: '0+10x15'
      - series: 'dtfcn_requests_total{instance="s2:9090", method="Segment", code="OK"}'
        values: '0+50x15'
      - series: 'dtfcn_requests_total{instance="s2:9090", method="Segment", code="INVALID_ARGUMENT"}'
        values: '0+50x15'
    alert_rule_test:
      - eval_time: 12m
        alertname: DtfcnServerErrors
        exp_alerts:
          - exp_labels: {severity: page, instance: "s1:9090"}
            exp_annotations:
              summary: "more than 5% of calls to s1:9090 fail on the server's side"

  - name: slow Segment and late stream labels
    interval: 1m
    input_series:
      # Every Segment call takes between 1 and 2.5 s; every stream label is 0.1-0.25 s late.
      - series: 'dtfcn_request_duration_seconds_bucket{instance="s1:9090", method="Segment", le="0.5"}'
        values: '0x20'
      - series: 'dtfcn_request_duration_seconds_bucket{instance="s1:9090", method="Segment", le="1"}'
        values: '0x20'
      - series: 'dtfcn_request_duration_seconds_bucket{instance="s1:9090", method="Segment", le="2.5"}'
        values: '0+10x20'
      - series: 'dtfcn_request_duration_seconds_bucket{instance="s1:9090", method="Segment", le="+Inf"}'
        values: '0+10x20'
      - series: 'dtfcn_stream_final_label_delay_seconds_bucket{instance="s1:9090", le="0.05"}'
        values: '0x20'
      - series: 'dtfcn_stream_final_label_delay_seconds_bucket{instance="s1:9090", le="0.1"}'
        values: '0x20'
      - series: 'dtfcn_stream_final_label_delay_seconds_bucket{instance="s1:9090", le="0.25"}'
        values: '0+100x20'
      - series: 'dtfcn_stream_final_label_delay_seconds_bucket{instance="s1:9090", le="+Inf"}'
        values: '0+100x20'
    alert_rule_test:
      - eval_time: 18m
        alertname: DtfcnSegmentLatencyHigh
        exp_alerts:
          - exp_labels: {severity: ticket, instance: "s1:9090"}
            exp_annotations:
              summary: "Segment p99 latency on s1:9090 is above 0.5 s"
      - eval_time: 12m
        alertname: DtfcnStreamLabelsLate
        exp_alerts:
          - exp_labels: {severity: page, instance: "s1:9090"}
            exp_annotations:
              summary: "final stream labels on s1:9090 arrive more than 50 ms late (p99)"

  - name: model load failure and failed training job
    interval: 1m
    input_series:
      - series: 'dtfcn_model_loads_total{instance="s1:9090", model="walker", result="failure"}'
        values: '0 0 1 1 1'
      - series: 'dtfcn_trainer_jobs_finished_total{instance="t1:9091", state="FAILED"}'
        values: '0 0 0 1 1'
      - series: 'dtfcn_trainer_jobs_finished_total{instance="t1:9091", state="SUCCEEDED"}'
        values: '0 1 2 3 4'
    alert_rule_test:
      - eval_time: 1m
        alertname: DtfcnModelLoadFailures
        exp_alerts: []
      - eval_time: 3m
        alertname: DtfcnModelLoadFailures
        exp_alerts:
          - exp_labels: {severity: ticket, instance: "s1:9090", model: walker, result: failure}
            exp_annotations:
              summary: "s1:9090 failed to load a version of walker; the previous one keeps serving"
      - eval_time: 4m
        alertname: DtfcnTrainingJobsFailing
        exp_alerts:
          - exp_labels: {severity: ticket, instance: "t1:9091", state: FAILED}
            exp_annotations:
              summary: "a training job failed on t1:9091 in the last hour"

  - name: a stream the idle check had to step
    interval: 1m
    input_series:
      - series: 'dtfcn_stream_idle_rescues_total{instance="s1:9090"}'
        values: '0 0 0 1 1'
    alert_rule_test:
      - eval_time: 2m
        alertname: DtfcnStreamWakeLost
        exp_alerts: []
      - eval_time: 4m
        alertname: DtfcnStreamWakeLost
        exp_alerts:
          - exp_labels: {severity: ticket, instance: "s1:9090"}
            exp_annotations:
              summary: "s1:9090: a stream waited a whole idle check (250 ms) for its step"

  - name: unknown motion 3x the held-out share
    interval: 1m
    input_series:
      # Version 3 held out 5 % and now labels 30 % of its checked frames unknown
      # (frames of calls with disable_unknown, counted only as segmented, do not
      # dilute it): fires.
      - series: 'dtfcn_frames_segmented_total{instance="s1:9090", model="walker", version="3"}'
        values: '0+12000x60'
      - series: 'dtfcn_novelty_checked_frames_total{instance="s1:9090", model="walker", version="3"}'
        values: '0+1200x60'
      - series: 'dtfcn_unknown_frames_total{instance="s1:9090", model="walker", version="3"}'
        values: '0+360x60'
      - series: 'dtfcn_model_heldout_unknown_fraction{instance="s1:9090", model="walker", version="3"}'
        values: '0.05x60'
      # Version 2 held out 12 % (3x is 36 %): the same 30 % is quiet.
      - series: 'dtfcn_novelty_checked_frames_total{instance="s1:9090", model="walker", version="2"}'
        values: '0+1200x60'
      - series: 'dtfcn_unknown_frames_total{instance="s1:9090", model="walker", version="2"}'
        values: '0+360x60'
      - series: 'dtfcn_model_heldout_unknown_fraction{instance="s1:9090", model="walker", version="2"}'
        values: '0.12x60'
      # Held out 0.1 %, now 0.5 %: five times, but below the 1 % floor.
      - series: 'dtfcn_novelty_checked_frames_total{instance="s1:9090", model="runner", version="1"}'
        values: '0+1200x60'
      - series: 'dtfcn_unknown_frames_total{instance="s1:9090", model="runner", version="1"}'
        values: '0+6x60'
      - series: 'dtfcn_model_heldout_unknown_fraction{instance="s1:9090", model="runner", version="1"}'
        values: '0.001x60'
      # Half unknown but only 100 frames a minute (3000 in 30 min): too few to say.
      - series: 'dtfcn_novelty_checked_frames_total{instance="s2:9090", model="walker", version="3"}'
        values: '0+100x60'
      - series: 'dtfcn_unknown_frames_total{instance="s2:9090", model="walker", version="3"}'
        values: '0+50x60'
      - series: 'dtfcn_model_heldout_unknown_fraction{instance="s2:9090", model="walker", version="3"}'
        values: '0.05x60'
    alert_rule_test:
      - eval_time: 5m
        alertname: DtfcnUnknownMotionHigh
        exp_alerts: []
      - eval_time: 40m
        alertname: DtfcnUnknownMotionHigh
        exp_alerts:
          - exp_labels: {severity: ticket, instance: "s1:9090", model: walker, version: "3"}
            exp_annotations:
              summary: "30% of the frames walker version 3 labelled on s1:9090 in 30 min are unknown motion, over 3x its held-out share"
