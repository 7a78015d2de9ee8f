#!/usr/bin/env bash
# Motion databases as they are, through the real binaries, with no option:
# CMU's own ASF/AMC takes (the skeleton found beside the take), CMU's Daz-rig
# BVH (feet without toe joints), a game-studio rig with Bandai Namco's joint
# names and Mixamo- and 3ds Max Biped-named rigs (written here from a CMU
# take), beside the rigs the built-in maps know (CMU BVH, Boxing_Toes,
# Qualisys, Plug-in Gait). Each is segmented by a real dtfcn-server; the AMC
# and the Daz BVH of one take get the same labels; inspect prints and writes
# the map; ingest, stream, view, render and training take AMC like BVH; a rig
# that cannot be placed is refused naming what is missing, or both joints a
# point could be.
#   cli_databases_test.sh DTFCN DTFCN_SERVER DTFCN_TRAINER CMU_DIR C3D_DIR GAIT_DIR
set -euo pipefail
dtfcn=$1
server=$2
trainer=$3
cmu_dir=$4
c3d_dir=$5
gait_dir=$6
source "$(dirname "$0")/services.sh"  # fail, start; $work, removed at exit
bvh_dir=/usr/share/assimp/models/BVH
amc=$cmu_dir/amc/13_11_forward_jump.amc
daz=$cmu_dir/daz/13_11.bvh
walk_amc=$cmu_dir/amc/16_15_walk.amc

# Rigs of other tools' names, written from CMU 01_01 (the same motion, renamed joints).
rename() {  # rename OUT FROM=TO... : whole joint names only
  local out=$1 script=()
  shift
  for pair in "$@"; do script+=(-e "s/^(\\s*(ROOT|JOINT) )${pair%%=*}\\s*\$/\\1${pair#*=}/"); done
  sed -E "${script[@]}" "$bvh_dir/01_01.bvh" >"$out"
}
rename "$work/bandai.bvh" LHipJoint=HipRoot_L RHipJoint=HipRoot_R LeftUpLeg=UpperLeg_L RightUpLeg=UpperLeg_R \
  LeftLeg=LowerLeg_L RightLeg=LowerLeg_R LeftFoot=Foot_L RightFoot=Foot_R LeftToeBase=Toes_L RightToeBase=Toes_R \
  LowerBack=Waist Spine1=Chest Neck1=NeckTop LeftShoulder=Shoulder_L RightShoulder=Shoulder_R LeftArm=UpperArm_L \
  RightArm=UpperArm_R LeftForeArm=LowerArm_L RightForeArm=LowerArm_R LeftHand=Hand_L RightHand=Hand_R \
  LeftFingerBase=Finger_L RightFingerBase=Finger_R LFingers=Index_L RFingers=Index_R LThumb=Thumb_L RThumb=Thumb_R
rename "$work/mixamo.bvh" Hips=mixamorig:Hips LHipJoint=mixamorig:LHipJoint RHipJoint=mixamorig:RHipJoint \
  LeftUpLeg=mixamorig:LeftUpLeg RightUpLeg=mixamorig:RightUpLeg LeftLeg=mixamorig:LeftLeg RightLeg=mixamorig:RightLeg \
  LeftFoot=mixamorig:LeftFoot RightFoot=mixamorig:RightFoot LeftToeBase=mixamorig:LeftToeBase \
  RightToeBase=mixamorig:RightToeBase LowerBack=mixamorig:Spine Spine=mixamorig:Spine1 Spine1=mixamorig:Spine2 \
  Neck=mixamorig:Neck Neck1=mixamorig:Neck1 Head=mixamorig:Head LeftShoulder=mixamorig:LeftShoulder \
  RightShoulder=mixamorig:RightShoulder LeftArm=mixamorig:LeftArm RightArm=mixamorig:RightArm \
  LeftForeArm=mixamorig:LeftForeArm RightForeArm=mixamorig:RightForeArm LeftHand=mixamorig:LeftHand \
  RightHand=mixamorig:RightHand LeftFingerBase=mixamorig:LeftHandIndex1 RightFingerBase=mixamorig:RightHandIndex1 \
  LFingers=mixamorig:LeftHandIndex2 RFingers=mixamorig:RightHandIndex2 LThumb=mixamorig:LeftHandThumb1 \
  RThumb=mixamorig:RightHandThumb1
rename "$work/biped.bvh" "Hips=Bip01 Pelvis" "LHipJoint=Bip01 L Hip" "RHipJoint=Bip01 R Hip" "LeftUpLeg=Bip01 L Thigh" \
  "RightUpLeg=Bip01 R Thigh" "LeftLeg=Bip01 L Calf" "RightLeg=Bip01 R Calf" "LeftFoot=Bip01 L Foot" \
  "RightFoot=Bip01 R Foot" "LeftToeBase=Bip01 L Toe0" "RightToeBase=Bip01 R Toe0" "LowerBack=Bip01 Spine" \
  "Spine=Bip01 Spine1" "Spine1=Bip01 Spine2" "Neck=Bip01 Neck" "Neck1=Bip01 Neck1" "Head=Bip01 Head" \
  "LeftShoulder=Bip01 L Clavicle" "RightShoulder=Bip01 R Clavicle" "LeftArm=Bip01 L UpperArm" \
  "RightArm=Bip01 R UpperArm" "LeftForeArm=Bip01 L Forearm" "RightForeArm=Bip01 R Forearm" "LeftHand=Bip01 L Hand" \
  "RightHand=Bip01 R Hand" "LeftFingerBase=Bip01 L Finger0" "RightFingerBase=Bip01 R Finger0" \
  "LFingers=Bip01 L Finger01" "RFingers=Bip01 R Finger01" "LThumb=Bip01 L Finger1" "RThumb=Bip01 R Finger1"
grep -q "JOINT UpperLeg_L" "$work/bandai.bvh" && grep -q "JOINT Bip01 L Thigh" "$work/biped.bvh" \
  && grep -q "JOINT mixamorig:Spine2" "$work/mixamo.bvh" || fail "the renamed rigs were not written"
# Knees no name says (LowerLeg -> Shank_Twist), and a second left thigh, on the arm's chain.
sed -E 's/LowerLeg_([LR])$/Shank_Twist_\1/' "$work/bandai.bvh" >"$work/no-knees.bvh"
sed -E 's/^(\s*JOINT )Finger_L$/\1UpperLeg_L2/' "$work/bandai.bvh" >"$work/ambiguous.bvh"

# inspect: the map each rig is read with, and the points it found.
"$dtfcn" inspect "$amc" >"$work/inspect-amc.txt" || fail "inspect AMC: $(cat "$work/inspect-amc.txt")"
grep -q "AMC of skeleton $cmu_dir/amc/13.asf ('VICON', 30 bones, units length 0.45, angles in degrees), 31 joints, 415 frames at 120.000 Hz" \
  "$work/inspect-amc.txt" || fail "inspect AMC: $(head -1 "$work/inspect-amc.txt")"
grep -q "skeleton map: cmu-asf (all 18 canonical points)" "$work/inspect-amc.txt" || fail "inspect AMC map: $(cat "$work/inspect-amc.txt")"
"$dtfcn" inspect "$daz" >"$work/inspect-daz.txt" || fail "inspect Daz: $(cat "$work/inspect-daz.txt")"
grep -q "skeleton map: auto (all 18 canonical points)" "$work/inspect-daz.txt" || fail "inspect Daz map: $(cat "$work/inspect-daz.txt")"
grep -q "left_toe = lFoot_end, right_toe = rFoot_end" "$work/inspect-daz.txt" || fail "Daz toes: $(cat "$work/inspect-daz.txt")"
"$dtfcn" inspect "$work/bandai.bvh" --write_map "$work/bandai.map" >"$work/inspect-bandai.txt" \
  || fail "inspect --write_map: $(cat "$work/inspect-bandai.txt")"
grep -q "pelvis = pelvis_from(UpperLeg_L UpperLeg_R Chest), left_hip = UpperLeg_L" "$work/inspect-bandai.txt" || fail "inspect Bandai: $(cat "$work/inspect-bandai.txt")"
grep -q "^left_knee = LowerLeg_L$" "$work/bandai.map" || fail "written map: $(cat "$work/bandai.map")"
grep -q "^name bandai$" "$work/bandai.map" || fail "written map's name: $(head -3 "$work/bandai.map")"
# The written map, edited, is honoured by inspect (the hand's end as the wrist).
sed -e 's/^left_wrist = Hand_L$/left_wrist = Finger_L/' -e 's/^name bandai$/name bandai-edited/' "$work/bandai.map" >"$work/edited.map"
"$dtfcn" inspect "$work/bandai.bvh" --skeleton_map "$work/edited.map" >"$work/inspect-edited.txt"
grep -q "skeleton map: bandai-edited (all 18" "$work/inspect-edited.txt" && grep -q "left_wrist = Finger_L" "$work/inspect-edited.txt" \
  || fail "inspect --skeleton_map: $(cat "$work/inspect-edited.txt")"
"$dtfcn" inspect "$work/no-knees.bvh" >"$work/inspect-no-knees.txt"
grep -q "skeleton map: none fits: .*finds no left_knee .*closest: Shank_Twist_L" "$work/inspect-no-knees.txt" \
  || fail "inspect a rig without knees: $(cat "$work/inspect-no-knees.txt")"

# A model of the canonical body, from synthetic takes with jumps (CMU 13_11 is forward jumps).
"$dtfcn" synth --out "$work/data" --sequences 30 --seed 1 --fps 30 --motions jump,run,sit_down >/dev/null
"$trainer" train --data "$work/data" --body canonical --folds 2 --epochs 30 --quiet \
  --out "$work/repo/anybody" >"$work/train.txt" || fail "train: $(tail -3 "$work/train.txt")"

# A dataset of AMC takes (each skeleton beside its take) trains like one of BVH takes.
mkdir -p "$work/amc-data"
cp "$amc" "$walk_amc" "$cmu_dir/amc/13.asf" "$cmu_dir/amc/16.asf" "$work/amc-data/"
printf '# start end label (end exclusive)\n0 415 jump\n' >"$work/amc-data/13_11.segments"
printf '0 100 standing\n100 %d walk\n' "$(grep -c '^[0-9][0-9]*$' "$walk_amc")" >"$work/amc-data/16_15.segments"
cat >"$work/amc-data/manifest.json" <<'JSON'
{"name": "cmu-amc", "frame_rate": 120, "label_names": ["standing", "walk", "jump"],
 "sequences": [{"motion": "13_11_forward_jump.amc", "labels": "13_11.segments"},
               {"motion": "16_15_walk.amc", "labels": "16_15.segments"}]}
JSON
"$dtfcn" dataset "$work/amc-data" >"$work/amc-dataset.txt" || fail "dataset of AMC takes: $(cat "$work/amc-dataset.txt")"
grep -q "dataset cmu-amc: 2 sequences" "$work/amc-dataset.txt" || fail "AMC dataset: $(head -2 "$work/amc-dataset.txt")"
"$trainer" train --data "$work/amc-data" --body canonical --folds 2 --epochs 1 --channels 8 --quiet \
  --out "$work/amc-repo/amc" >"$work/amc-train.txt" || fail "train on AMC takes: $(tail -3 "$work/amc-train.txt")"
[[ -f "$work/amc-repo/amc/1/model_card.json" ]] || fail "no model from the AMC takes"

start server "$work/server.log" "$server" --model_repository "$work/repo"
[[ -n "$server_port" ]] || fail "server did not start: $(cat "$work/server.log")"
S="--server 127.0.0.1:$server_port"

# Every rig, no option: each finds its map.
check_map() {  # check_map FILE FRAMES MAP
  "$dtfcn" segment "$1" $S >"$work/seg.txt" 2>&1 || fail "segment $(basename "$1"): $(cat "$work/seg.txt")"
  grep -q "$(basename "$1"): $2 frames at [0-9.]* Hz, model anybody version 1, skeleton map $3" "$work/seg.txt" \
    || fail "segment $(basename "$1"): $(head -2 "$work/seg.txt")"
}
check_map "$bvh_dir/01_01.bvh" 2752 cmu
check_map "$amc" 415 cmu-asf
check_map "$daz" 416 auto
check_map "$work/bandai.bvh" 2752 auto
check_map "$work/mixamo.bvh" 2752 mixamo
check_map "$work/biped.bvh" 2752 biped
check_map "$bvh_dir/Boxing_Toes.bvh" 3070 boxing
check_map "$c3d_dir/Qualisys.c3d" 340 qualisys
check_map "$gait_dir/kineticstoolkit/walk.c3d" 221 plug-in-gait

# One take, two formats: the AMC's frame t is the Daz BVH's t + 1 (its first frame a T-pose).
"$dtfcn" segment "$amc" "$daz" $S --format json --no_unknown >"$work/both.jsonl" || fail "segment AMC and Daz: $(cat "$work/both.jsonl")"
/usr/bin/python3 -c "
import json, sys
amc, daz = [json.loads(l) for l in open(sys.argv[1])]
def frames(r):
    out = [None] * int(r['num_frames'])
    for s in r['segments']:
        out[int(s.get('start_frame', 0)):int(s['end_frame'])] = [s['label']] * (int(s['end_frame']) - int(s.get('start_frame', 0)))
    return out
a, d = frames(amc), frames(daz)[1:]
same = sum(x == y for x, y in zip(a, d)) / len(a)
jumps = a.count('jump') / len(a)
print(f'AMC and Daz BVH of CMU 13_11: the same label on {same:.3f} of {len(a)} frames ({jumps:.2f} of the AMC\'s are jump)')
assert amc['format'] == 'amc' and daz['format'] == 'bvh', (amc['format'], daz['format'])
# The rigs differ where their conventions do (Daz's neck joint is CMU's upper neck, its hands a bone further):
# 0.68 measured; the model must see the jumps, or agreeing would be no test.
assert jumps >= 0.25 and same >= 0.55, (jumps, same)
" "$work/both.jsonl" >"$work/agree.txt" || fail "AMC vs Daz labels: $(cat "$work/agree.txt")"
cat "$work/agree.txt"

# A rig without knees, and one whose left foot is ambiguous, are refused naming what is wrong.
if "$dtfcn" segment "$work/no-knees.bvh" $S 2>"$work/err.txt" >/dev/null; then fail "a rig without knees was segmented"; fi
grep -q "finds no left_knee .*closest: Shank_Twist_L" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
if "$dtfcn" segment "$work/ambiguous.bvh" $S 2>"$work/err.txt" >/dev/null; then fail "an ambiguous rig was segmented"; fi
grep -q "left_hip could be 'UpperLeg_L' or 'UpperLeg_L2'" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"

# An AMC without its skeleton beside it, then with --asf.
mkdir -p "$work/alone"
cp "$amc" "$work/alone/"
if "$dtfcn" segment "$work/alone/13_11_forward_jump.amc" $S 2>"$work/err.txt" >/dev/null; then fail "an AMC without skeleton was read"; fi
grep -q "no skeleton for the take: looked for .*13.asf .* --asf FILE" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
"$dtfcn" segment "$work/alone/13_11_forward_jump.amc" --asf "$cmu_dir/amc/13.asf" $S | grep -q "skeleton map cmu-asf" \
  || fail "segment --asf"

# Streamed as a live capture, an AMC and the Daz BVH (its End Sites sent as joints) give Segment's segments.
rows() { grep -E '^ +[0-9]+ +[0-9]+ ' "$1" | awk '{print $1, $2, $3, $4, $5}'; }
for take in "$amc" "$daz" "$work/bandai.bvh"; do
  "$dtfcn" segment "$take" $S --no_unknown >"$work/seg.txt"
  "$dtfcn" stream "$take" $S --no_unknown --rate 0 --chunk_frames 7 >"$work/stream.txt" || fail "stream $take: $(tail -3 "$work/stream.txt")"
  grep -q "skeleton map " "$work/stream.txt" || fail "stream $take: $(head -2 "$work/stream.txt")"
  [[ -n "$(rows "$work/seg.txt")" ]] || fail "no segment rows for $take"
  diff <(rows "$work/seg.txt") <(rows "$work/stream.txt") >"$work/stream.diff" || fail "stream != segment for $take: $(head "$work/stream.diff")"
done

# ingest of a folder mixing BVH, C3D and ASF/AMC takes: a record each (the skeletons are no takes).
mkdir -p "$work/takes/cmu"
cp "$amc" "$walk_amc" "$cmu_dir/amc/13.asf" "$cmu_dir/amc/16.asf" "$work/takes/cmu/"
cp "$daz" "$work/takes/daz.bvh"
ln -s "$c3d_dir/Qualisys.c3d" "$work/takes/qualisys.c3d"
cp "$work/bandai.bvh" "$work/takes/"
"$dtfcn" ingest "$work/takes" --out "$work/ingest.sqlite" $S >"$work/ingest.txt" || fail "ingest: $(cat "$work/ingest.txt")"
grep -q "5 motion files" "$work/ingest.txt" || fail "ingest: $(head -3 "$work/ingest.txt")"
[[ "$(sqlite3 "$work/ingest.sqlite" "SELECT format || ' ' || skeleton_map FROM takes ORDER BY file" | sort | tr '\n' ',')" \
   == "amc cmu-asf,amc cmu-asf,bvh auto,bvh auto,c3d qualisys," ]] \
  || fail "ingest records: $(sqlite3 "$work/ingest.sqlite" "SELECT file, format, skeleton_map FROM takes")"

# view and render draw an AMC take.
"$dtfcn" view "$amc" --out "$work/view" $S >"$work/view.txt" || fail "view AMC: $(cat "$work/view.txt")"
ls "$work/view"/*.html >/dev/null || fail "view wrote no page: $(cat "$work/view.txt")"
"$dtfcn" render "$amc" -o "$work/amc.png" --model anybody $S >"$work/render.txt" 2>&1 || fail "render AMC: $(cat "$work/render.txt")"
[[ -s "$work/amc.png" ]] || fail "render AMC: no picture"
echo "PASS"
