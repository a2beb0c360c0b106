#!/usr/bin/env bash
# Screenshots of the operator application (docs/gui.md) in each state, under Xvfb, at
# 1920x1080 and 1366x768, into a folder (default build/gui_screenshots; not committed).
#   bash scripts/gui_screenshots.sh [out-dir]
# Needs build/mirrorcap and build/mirrorcap-gui (cmake --build build --target mirrorcap-gui)
# and xvfb-run (scripts/setup.sh installs xvfb). The window grabs itself (QWidget::grab).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$root/build}
out=${1:-$build/gui_screenshots}
mkdir -p "$out"
face=$root/fixtures/data/face
base=$out/.session-base
rm -rf "$base"
"$build/mirrorcap" track --input "$face" --layout "$face/layout.json" --rig "$face/rig_truth.json" \
  --session "$base" --quiet >/dev/null
export XDG_CONFIG_HOME=$out/.config XDG_DATA_HOME=$out/.data XDG_RUNTIME_DIR=$out/.runtime
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"

# state name, then mirrorcap-gui options ("-" for no session: the start page)
states=(
  "start|-"
  "open|"
  "selected-epipolar|--select M05"
  "flagged-frame|--do next_flagged,next_flagged,next_flagged --select M09 --do view_2"
  "unmirrored|--unmirror --select M05"
  "edits-history|--do next_marker,nudge_right,nudge_right,fine_down,next_frame,next_marker,occlude,undo"
  "help-overlay|--do help"
  "retrack-running|--retrack-delay-ms 400 --do next_marker,retrack_forward"
  "retracked-marks|--do next_marker,nudge_right,retrack_forward"
  "swap-suspect|--do view_2 --select M09"
  "new-take-dialog|take"
  "details|--do next_frame,next_frame,next_frame,next_frame,next_frame,next_frame,next_frame,mode_details,compute_details"
  "details-overlay|--do next_frame,next_frame,next_frame,next_frame,next_frame,next_frame,next_frame,mode_details,confidence_overlay,compute_details"
  "layout|--do mode_layout"
  "export|--do mode_export"
  "export-done|--do mode_export,click:export_trajectories"
  "review-3d|--select M05 --do next_frame,next_frame,next_frame,next_frame,next_frame,mode_review"
  "calibrate|- --do mode_calibrate"
  "calibrate-done|- --do mode_calibrate,fill:calib_input=$root/fixtures/data/calib,fill:calib_layout=$root/fixtures/data/calib/layout.json,fill:calib_target=chessboard:9x6:15,fill:calib_out=$out/rig.json,click:calibrate"
)
for size in 1920x1080 1366x768; do
  for entry in "${states[@]}"; do
    name=${entry%%|*}
    opts=${entry#*|}
    session=$out/take01
    rm -rf "$session"
    cp -r "$base" "$session"
    args=("$session")
    if [ "$opts" = "-" ]; then args=(); opts=""; fi
    if [ "${opts:0:2}" = "- " ]; then args=(); opts=${opts:2}; fi  # no session, with options
    if [ "$opts" = "take" ]; then args=("$face"); opts=""; fi  # a take without a session
    # shellcheck disable=SC2086  # the options are words
    xvfb-run -a -s "-screen 0 ${size}x24" "$build/mirrorcap-gui" "${args[@]}" $opts \
      --size "$size" --screenshot "$out/${name}_${size}.png" 2>/dev/null | grep -v '^$' || true
  done
done
# Capture mode against the emulated V4L2 camera (tests/fake_v4l2, LD_PRELOAD) playing the
# fixture's frames, with the layout and live marker detection over the preview.
fake=$build/tests/libmirrorcap_fake_v4l2.so
if [ -f "$fake" ]; then
  frames=$out/.fake-frames
  rm -rf "$frames" && mkdir -p "$frames" && cp "$face"/frame_*.png "$frames"/
  for size in 1920x1080 1366x768; do
    MIRRORCAP_V4L2_DEVICES=/dev/fake-video0 LD_PRELOAD=$fake FAKE_V4L2_SOURCE=$frames \
      FAKE_V4L2_FORMATS=YUYV FAKE_V4L2_SIZES=640x360 FAKE_V4L2_FPS=30 \
      xvfb-run -a -s "-screen 0 ${size}x24" "$build/mirrorcap-gui" \
      --do "mode_capture,fill:capture_layout=$face/layout.json,click:capture_detect,click:capture_preview" \
      --size "$size" --screenshot "$out/capture_${size}.png" 2>/dev/null | grep -v '^$' || true
  done
  rm -rf "$frames"
fi
# HiDPI: 200 % scaling (QT_SCALE_FACTOR=2) on a 3840x2160 screen: an image pixel covers
# several device pixels and must come out as a sharp square, the text at twice the pixels.
session=$out/take01
rm -rf "$session" && cp -r "$base" "$session"
QT_SCALE_FACTOR=2 xvfb-run -a -s "-screen 0 3840x2160x24" "$build/mirrorcap-gui" "$session" \
  --select M05 --size 1920x1080 --screenshot "$out/hidpi-200_1920x1080.png" 2>/dev/null | grep -v '^$' || true
rm -rf "$out/take01" "$out"/take01_* "$base"
echo "screenshots in $out"
