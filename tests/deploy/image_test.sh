#!/usr/bin/env bash
# The image, built and run: deploy/image.sh builds it, then dtfcn-trainer and
# dtfcn-server containers run from it over host folders mounted as volumes
# (owned by an unprivileged host user, not by the image's uid), the host's
# dtfcn trains a model through the trainer container, the server container
# loads it by itself and segments a BVH and a C3D take; health, /metrics,
# SIGTERM's drain and exit code, and the processes' users are checked. Then
# deploy/k8s' server and trainer Deployments run under `podman kube play`
# and their probes' services answer as the manifests expect. Prints the
# image's size and its layers'.
#   image_test.sh DTFCN [IMAGE]     (root; podman; IMAGE default dtfcn:test)
# DTFCN_IMAGE_BUILT=1 uses IMAGE as it is instead of building it.
set -euo pipefail
dtfcn=$(realpath "$1")
image=${2:-dtfcn:test}
root=$(cd "$(dirname "$0")/../.." && pwd)
source "$root/tests/integration/services.sh"  # fail; $work, removed at exit
[[ $(id -u) -eq 0 ]] || fail "run as root (podman containers with host-owned volumes of another uid)"
command -v podman >/dev/null || fail "podman is not installed (deploy/install-deps.sh --image)"
bvh=/usr/share/assimp/models/BVH/01_01.bvh
c3d=$root/tests/data/mocap/c3d/Qualisys.c3d
host_uid=4242  # "the host user": owns the volumes; neither root nor the image's 10001
name=dtfcn-image-test-$$
containers=()
cleanup() {
  for c in "${containers[@]}"; do podman rm -f -t 0 "$c" >/dev/null 2>&1 || true; done
  podman kube down "$work/server-kube.yaml" >/dev/null 2>&1 || true
  podman kube down "$work/trainer-kube.yaml" >/dev/null 2>&1 || true
  podman volume rm -f "$name-models" "$name-datasets" "$name-state" >/dev/null 2>&1 || true
  podman secret rm "$name-token" >/dev/null 2>&1 || true
  finish "$1" "$work"
}
trap 'cleanup $?' EXIT

if [[ ${DTFCN_IMAGE_BUILT:-0} != 1 ]]; then
  bash "$root/deploy/image.sh" "$image" >"$work/build.log" 2>&1 || { tail -n 40 "$work/build.log"; fail "image build"; }
  grep "image.sh: built" "$work/build.log"
fi
echo "== image $image: $(podman image inspect "$image" --format '{{.Size}}' | awk '{printf "%.0f MB", $1 / 1e6}')"
podman history --format '{{.Size}}\t{{.CreatedBy}}' "$image" | cut -c1-150

host_port() { podman port "$1" "$2" | head -n1 | sed 's/.*://'; }
wait_for() {  # wait_for SECONDS COMMAND...: until COMMAND succeeds
  local seconds=$1
  shift
  for _ in $(seq 1 $((seconds * 4))); do "$@" >/dev/null 2>&1 && return 0; sleep 0.25; done
  return 1
}
uid_of() { podman exec "$1" awk '/^Uid:/ {print $2}' /proc/1/status; }
stop_and_check_drain() {  # SIGTERM, a drain line in the log, exit code 0
  local c=$1
  podman stop -t 60 "$c" >/dev/null
  [[ $(podman inspect "$c" --format '{{.State.ExitCode}}') == 0 ]] ||
    fail "$c exited $(podman inspect "$c" --format '{{.State.ExitCode}}'): $(podman logs "$c" 2>&1 | tail -n 5)"
  podman logs "$c" 2>&1 | grep -Eq "draining|stopping \(calls" || fail "$c did not drain on SIGTERM: $(podman logs "$c" 2>&1 | tail -n 5)"
}

# The host's folders: a dataset, an empty model repository, the trainer's state.
mkdir -p "$work/datasets" "$work/models" "$work/state"
"$dtfcn" synth --out "$work/datasets/synth" --sequences 6 --min_frames 300 --max_frames 400 --fps 30 >/dev/null
chown -R "$host_uid:$host_uid" "$work/datasets" "$work/models" "$work/state"
chmod 755 "$work"

echo "== dtfcn-trainer as the host user $host_uid, dtfcn-server as the image's user"
podman run -d --name "$name-trainer" --user "$host_uid:$host_uid" \
  -v "$work/datasets:/datasets:ro" -v "$work/models:/models" -v "$work/state:/state" \
  -p 127.0.0.1::8501 -p 127.0.0.1::9091 --entrypoint dtfcn-trainer "$image" \
  --data_root=/datasets --model_repository=/models --state_dir=/state --host=0.0.0.0 --port=8501 \
  --metrics_port=9091 >/dev/null
containers+=("$name-trainer")
podman run -d --name "$name-server" -v "$work/models:/models:ro" -p 127.0.0.1::8500 -p 127.0.0.1::9090 "$image" \
  --model_repository=/models --host=0.0.0.0 --port=8500 --metrics_port=9090 --repository_poll_seconds=1 >/dev/null
containers+=("$name-server")
T=127.0.0.1:$(host_port "$name-trainer" 8501)
S=127.0.0.1:$(host_port "$name-server" 8500)
server_metrics=127.0.0.1:$(host_port "$name-server" 9090)
trainer_metrics=127.0.0.1:$(host_port "$name-trainer" 9091)
wait_for 60 curl -sf "http://$server_metrics/metrics" || fail "server container: $(podman logs "$name-server" 2>&1 | tail)"
wait_for 60 curl -sf "http://$trainer_metrics/metrics" || fail "trainer container: $(podman logs "$name-trainer" 2>&1 | tail)"
[[ $(uid_of "$name-server") == 10001 ]] || fail "dtfcn-server runs as uid $(uid_of "$name-server"), not 10001"
[[ $(uid_of "$name-trainer") == "$host_uid" ]] || fail "dtfcn-trainer runs as uid $(uid_of "$name-trainer")"
echo "   uids: server $(uid_of "$name-server"), trainer $(uid_of "$name-trainer")"
# Alive, not ready: no model yet.
health=$("$dtfcn" health --server "$S" --trainer "$T" --format json 2>/dev/null || true)
grep -q '"dtfcn-server"[^}]*"status":"NOT_SERVING"' <<<"$health" || fail "server health before a model: $health"
grep -q '"dtfcn-trainer"[^}]*"status":"SERVING"' <<<"$health" || fail "trainer health: $health"

echo "== training through the trainer container"
"$dtfcn" train submit --trainer "$T" --data synth --model anybody --body canonical --folds 2 --epochs 2 \
  --channels 8 --publish always --watch >"$work/train.log" 2>&1 || fail "training: $(tail "$work/train.log")"
[[ -z $(find "$work/models" ! -user "$host_uid") ]] || fail "files in the repository not owned by the host user"
wait_for 60 "$dtfcn" health --server "$S" --trainer "$T" || fail "the server never loaded the model: $(podman logs "$name-server" 2>&1 | tail)"
echo "   published and loaded: $("$dtfcn" models --server "$S" --format csv | tail -n +2 | tr '\n' ' ')"

echo "== segmenting through the server container"
"$dtfcn" segment --server "$S" --format json "$bvh" >"$work/bvh.json" || fail "segment 01_01.bvh"
"$dtfcn" segment --server "$S" --format json "$c3d" >"$work/c3d.json" || fail "segment Qualisys.c3d"
/usr/bin/python3 - "$work/bvh.json" "$work/c3d.json" <<'PY'
import json, sys
for path, frames in zip(sys.argv[1:], (2752, None)):
    record = json.load(open(path))
    record = record[0] if isinstance(record, list) else record
    segments = record["segments"]
    assert segments and segments[0]["start_frame"] == 0, path
    assert segments[-1]["end_frame"] == record["num_frames"], path
    assert frames is None or record["num_frames"] == frames, (path, record["num_frames"])
    labels = sorted({s["label"] for s in segments})
    print(f"   {record.get('file', path.rsplit('/', 1)[-1])}: {record['num_frames']} frames, "
          f"{len(segments)} segments ({', '.join(labels)})")
PY
series=$(curl -sf "http://$server_metrics/metrics" | grep -c '^dtfcn_')
((series >= 20)) || fail "the server exports $series dtfcn_ series"
curl -sf "http://$server_metrics/metrics" | grep '^dtfcn_requests_total{' | grep 'method="Segment"' |
  grep -q 'code="OK"' || fail "no Segment OK in the server's metrics"
echo "   /metrics: $series dtfcn_ series from the server, $(curl -sf "http://$trainer_metrics/metrics" | grep -c '^dtfcn_') from the trainer"

echo "== SIGTERM: both drain and exit 0"
stop_and_check_drain "$name-server"
stop_and_check_drain "$name-trainer"

echo "== deploy/k8s under podman kube play"
podman volume create "$name-models" >/dev/null
podman volume create "$name-datasets" >/dev/null
podman volume create "$name-state" >/dev/null
# The volumes as a cluster's disks would be: the published model, the dataset.
podman run --rm --user 0 -v "$work/models:/from:ro" -v "$name-models:/models" --entrypoint /bin/cp "$image" -a /from/. /models/
podman run --rm --user 0 -v "$work/datasets:/from:ro" -v "$name-datasets:/datasets" --entrypoint /bin/cp "$image" -a /from/. /datasets/
podman run --rm --user 0 -v "$name-models:/models" -v "$name-datasets:/datasets" -v "$name-state:/state" \
  --entrypoint /bin/chown "$image" -R 10001:10001 /models /datasets /state
mkdir -p "$work/secret" && head -c 24 /dev/urandom | base64 >"$work/secret/token"
chmod 755 "$work/secret" && chmod 644 "$work/secret/token"
/usr/bin/python3 "$root/tests/deploy/kube_play_manifest.py" "$root/deploy/k8s/server.yaml" "$image" "$name" \
  >"$work/server-kube.yaml"
/usr/bin/python3 "$root/tests/deploy/kube_play_manifest.py" "$root/deploy/k8s/trainer.yaml" "$image" "$name" \
  "$work/secret/token" >"$work/trainer-kube.yaml"
podman kube play "$work/server-kube.yaml" >"$work/kube.log" 2>&1 || fail "kube play server.yaml: $(cat "$work/kube.log")"
podman kube play "$work/trainer-kube.yaml" >>"$work/kube.log" 2>&1 || fail "kube play trainer.yaml: $(cat "$work/kube.log")"
/usr/bin/python3 "$root/tests/deploy/kube_probes.py" "$work/server-kube.yaml" "$work/trainer-kube.yaml" \
  >"$work/probes.txt" || fail "probes: $(cat "$work/probes.txt")"
cat "$work/probes.txt"
for deployment in dtfcn-server dtfcn-trainer; do  # the manifests' runAsUser
  c=$(podman ps --format '{{.Names}}' | grep "^$name-$deployment-pod-" | grep -v infra | head -n1)
  [[ $(uid_of "$c") == 10001 ]] || fail "the $deployment pod runs as uid $(uid_of "$c"), not 10001"
done
kube_server=$(awk '$1 == "dtfcn-server" {print $2; exit}' "$work/probes.txt")
"$dtfcn" segment --server "$kube_server" "$bvh" >"$work/kube-bvh.txt" || fail "segment through the kube pod"
echo "   the dtfcn-server pod segments 01_01.bvh: $(wc -l <"$work/kube-bvh.txt") lines"
kube_trainer=$(awk '$1 == "dtfcn-trainer" {print $2; exit}' "$work/probes.txt")
"$dtfcn" train list --trainer "$kube_trainer" >/dev/null || fail "train list through the kube pod"
if "$dtfcn" train submit --trainer "$kube_trainer" --data synth --model x --epochs 1 >/dev/null 2>&1; then
  fail "the kube trainer took a job without its token"
fi
echo "image_test: OK"
