#!/usr/bin/env bash
# Training sessions of config/models/pose_motion.onnx (docs/models.md, "Shipped: pose_motion.onnx").
#   tools/make_pose_motion_data.sh OUT_DIR FIRST_SEED COUNT [mixed|varied|augmented|study|procedural|spin|poses|placed|people]
# Session s (seed s, group s) is randomised (room, furniture, multipath, mounting, channel residue, noise,
# body, clothing: core.sim.scene.randomised_spec) and drives its person by, in turn:
#   a training motion-capture clip (never a held-out person's: benchmarks/bench_generalisation.py),
#   the study's poses with everyday ones, or random poses;
# 'varied': as 'mixed', with every clip's trunk and arms changed by smooth random amounts of up to 15-35 deg and its
#   heading and path by up to 45-135 deg either way (simulate --motion-vary, --motion-turn; drawn from the seed);
# 'augmented': a training clip with another's arms (or procedural arms), played 0.7-1.4 times as fast;
# 'study': the study's poses and arms down; 'procedural': bending, crouching or all of core.sim.procedural;
# 'spin': a dancer's turns on one foot, balances in the passe and turns on both feet (procedural:spin);
# 'placed': poses (the study's with everyday ones, or random ones) held 1.0 m right to 1.4 m left of boresight
#   (simulate --stand-y, drawn from the seed): people who do not stand in front of the radar;
# 'people': two or three people side by side (seed odd: three, 0.9 m apart; even: two, 1.8 m apart), each
#   person's share of the cloud a sample with their skeleton (simulate --subjects; docs/models.md, "Several
#   people"): in turn holding the study's and everyday poses, random poses, or following training clips in lanes;
# 'poses' (config/models/pose_sim.onnx): in turn the study's poses with arms down (two sessions in four),
#   everyday poses with two of the study's, random poses with sitting and the freeze.
# 12 s each; one process per call (run two calls side by side on two cores). The views channels stored are
# pose_motion.onnx's (count, intensity, velocity and the frame-age channels recent, age); CHANNELS=... for others.
# PARAMS=FILE runs the DSP chain with a ROS parameter file's values (simulate --params; default: the nodes' defaults).
set -euo pipefail
out=$1; first=$2; count=$3; mode=${4:-mixed}
channels=${CHANNELS:-count,intensity,velocity,recent,age}
here=$(cd "$(dirname "$0")/.." && pwd)
mocap=${MOCAP:-$here/../shared/data/mocap/clips}
clips=(cmu_01_01 cmu_11_01 cmu_55_01 cmu_55_02_lambada cmu_05_01_retarget cmu_08_02 cmu_zombie cmu_charleston1)
poses="star,arms_raised,left_arm_extension,right_arm_extension,freeze,neutral,t_pose,arms_forward,squat,star_leg_raised,sit"
mkdir -p "$out"
for ((s = first; s < first + count; s++)); do
  target=$out/sim_$s.npz
  [[ -e $target ]] && continue
  if [[ $mode == study ]]; then
    source=(--poses "star,arms_raised,left_arm_extension,right_arm_extension,freeze,neutral")
  elif [[ $mode == poses ]]; then
    case $((s % 4)) in
      0|1) source=(--poses "star,arms_raised,left_arm_extension,right_arm_extension,freeze,neutral") ;;
      2) source=(--poses "neutral,t_pose,arms_forward,squat,star_leg_raised,sit,star,arms_raised") ;;
      3) source=(--poses "random,neutral,random,sit,random,freeze") ;;
    esac
  elif [[ $mode == placed ]]; then
    side=$(awk -v s="$s" 'BEGIN { srand(s); printf "%.2f", -1.0 + 2.4 * rand() }')
    (( s % 2 == 0 )) && source=(--poses "$poses") || source=(--poses "random,neutral,random,sit,random,arms_forward")
    source+=(--stand-y "$side")
  elif [[ $mode == people ]]; then
    n=$((2 + s % 2))
    case $((s / 2 % 3)) in
      0) source=(--poses "$poses") ;;
      1) source=(--poses "random,neutral,random,sit,random,arms_forward") ;;
      2) source=()
        for ((k = 0; k < n; k++)); do source+=(--motion "$mocap/${clips[$(( (s + 3 * k) % ${#clips[@]} ))]}.npz"); done ;;
    esac
    source+=(--subjects "$n")
  elif [[ $mode == augmented ]]; then
    # A training clip with the arms of another (or of procedural turning: arms anywhere in their ranges),
    # played 0.7-1.4 times as fast; clip, donor and rate drawn from the seed.
    donors=("${clips[@]}" procedural:turn)
    clip=$((s % ${#clips[@]})); donor=$(( (clip + 1 + (s / ${#clips[@]}) % (${#donors[@]} - 1)) % ${#donors[@]} ))
    [[ ${donors[$donor]} == procedural:* ]] && arms=${donors[$donor]} || arms=$mocap/${donors[$donor]}.npz
    rate=$(awk -v s="$s" 'BEGIN { srand(s); printf "%.2f", 0.7 + 0.7 * rand() }')
    source=(--motion "$mocap/${clips[$clip]}.npz" --motion-arms "$arms" --motion-rate "$rate")
  elif [[ $mode == procedural ]]; then
    kinds=(bend crouch mixed)
    source=(--motion "procedural:${kinds[$((s % 3))]}")
  elif [[ $mode == spin ]]; then
    source=(--motion procedural:spin)
  else case $((s % 5)) in
    0|1|2) source=(--motion "$mocap/${clips[$(( (s / 5 * 3 + s % 5) % ${#clips[@]} ))]}.npz")
      if [[ $mode == varied ]]; then
        read -r vary turn < <(awk -v s="$s" 'BEGIN { srand(s); printf "%.0f %.0f\n", 15 + 20 * rand(), 45 + 90 * rand() }')
        source+=(--motion-vary "$vary" --motion-turn "$turn")
      fi ;;
    3) source=(--poses "$poses") ;;
    4) source=(--poses "random,neutral,random,sit,random,arms_forward") ;;
  esac; fi
  OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 "${PYTHON:-$here/.venv/bin/python}" -m radarpose_ros.cli simulate --dataset "$target.part.npz" \
    --duration 12 --seed "$s" --group "$s" --randomise "${source[@]}" --features views --channels "$channels" \
    ${PARAMS:+--params "$PARAMS"} --no-progress >/dev/null
  mv "$target.part.npz" "$target"
done
