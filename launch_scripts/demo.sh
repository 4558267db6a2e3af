#!/usr/bin/env bash
# The docking demo (the README's main command): builds the suite, runs scanner_driver (built-in
# docking scenario), segmentation, model_matching, pose_kalman and obstacle_avoidance with the
# fts_monitor evaluation node, shows a progress line, then prints the paper's Table 1 (requirement,
# achieved RMS and max error, pass/fail) and writes a report folder (CSV/JSON of every estimate and
# truth, PNG plots).
#
# Options: those of launch_scripts/lib.sh, plus
#   --duration S   run length (default 120 s: the approach from 100 m to docking distance)
#   --report DIR   report folder (default reports/demo-<date>)
#
# DDS stays on this machine (127.0.0.1) unless FTS_DDS_LOCALHOST_ONLY=0 is exported. To watch the
# run from another shell: export ROS_DOMAIN_ID (same as here) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
# then `ros2 topic echo /fts/target/pose`.
source "$(dirname "$0")/lib.sh"
REPORT=""
ARGS=()
while [ $# -gt 0 ]; do
  case "$1" in
    --report) REPORT="$(fts_value "$1" "a folder" "${@:2}")" || exit 2; shift 2 ;;
    -h|--help)
      echo "usage: $0 [options]: the docking demo (the whole suite and fts_monitor), then Table 1"
      echo "Options of the demo:"
      echo "  --duration S        run length (default 120 s: the approach from 100 m to docking distance)"
      echo "  --report DIR        report folder (default reports/demo-<date>)"
      echo "  --scenario FILE     scenario (default config/scenarios/docking_demo.yaml)"
      echo "  --domain ID         ROS_DOMAIN_ID (default: the environment's, else a random one in 100..199)"
      echo "and those of every launch script:"
      fts_usage
      exit 0 ;;
    --) ARGS+=("$@"); break ;;
    *) ARGS+=("$1"); shift ;;
  esac
done
fts_parse_args "${ARGS[@]+"${ARGS[@]}"}"
[ -z "$REPORT" ] || REPORT="$(fts_abs "$REPORT")"
FTS_DURATION="${FTS_DURATION:-120}"
SCENARIO="${FTS_SCENARIO:-$FTS_ROOT/config/scenarios/docking_demo.yaml}"
[ -f "$SCENARIO" ] || fts_die "scenario '$SCENARIO' not found"
FTS_SCENARIO="$SCENARIO"
export FTS_DDS_LOCALHOST_ONLY="${FTS_DDS_LOCALHOST_ONLY:-1}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 100 + RANDOM % 100 ))}"
REPORT="${REPORT:-$FTS_ROOT/reports/demo-$(date +%Y%m%d-%H%M%S)}"
NODES=(scanner_driver segmentation model_matching pose_kalman obstacle_avoidance)
fts_ensure_built "${NODES[@]}" fts_monitor
echo "docking demo: scenario $(basename "$SCENARIO"), ${FTS_DURATION} s, ROS_DOMAIN_ID=$ROS_DOMAIN_ID, logs in $FTS_LOGS" >&2
trap fts_stop_all EXIT
fts_start_scanner
for n in "${NODES[@]:1}"; do fts_start "$n"; done
# The monitor runs in the foreground of the set: its progress line goes to the terminal.
mkdir -p "$FTS_LOGS"
(cd "$FTS_ROOT" && exec "$(fts_bin_dir)/fts_monitor" --ros-args -r "__ns:=$FTS_NS" \
   -p "duration_s:=$FTS_DURATION" -p "report_dir:=$REPORT" -p "scenario:=$(basename "$SCENARIO" .yaml)" \
   "${FTS_EXTRA[@]}") 2> "$FTS_LOGS/fts_monitor.log" > >(tee "$FTS_LOGS/fts_monitor.out") &
# The monitor's own pid (the subshell execs it; its output goes through tee).
MONITOR=$!
# Supervise: the run ends when the monitor finishes (or a node fails, or Ctrl-C / SIGTERM, on
# which the monitor writes the report of the run so far).
FTS_DURATION=""
status=0
signal_status=0
trap 'signal_status=130; kill -INT $MONITOR 2>/dev/null || true' INT
trap 'signal_status=143; kill -INT $MONITOR 2>/dev/null || true' TERM
while kill -0 "$MONITOR" 2>/dev/null; do
  for i in "${!FTS_PIDS[@]}"; do
    if ! kill -0 "${FTS_PIDS[$i]}" 2>/dev/null; then
      echo "demo: ${FTS_NAMES[$i]} stopped; last lines of its log:" >&2
      tail -n 15 "$FTS_LOGS/${FTS_NAMES[$i]}.log" >&2 || true
      kill -INT "$MONITOR" 2>/dev/null || true
      status=1
      break 2
    fi
  done
  sleep 0.5
done
# wait returns early when a trapped signal arrives: wait again while the monitor runs.
monitor_rc=0
while :; do
  monitor_rc=0; wait "$MONITOR" 2>/dev/null || monitor_rc=$?
  kill -0 "$MONITOR" 2>/dev/null || break
done
[ "$monitor_rc" = 0 ] || [ "$signal_status" != 0 ] || status=1
trap - INT TERM
# CPU of each node over the run (user + system time from /proc, as % of one core).
{
  hz=$(getconf CLK_TCK); total=0
  for i in "${!FTS_PIDS[@]}"; do
    pid=${FTS_PIDS[$i]}
    if [ -r "/proc/$pid/stat" ]; then
      read -r -a st < <(sed 's/^.*) //' "/proc/$pid/stat")
      ticks=$(( st[11] + st[12] )); start=${st[19]}
      up=$(awk '{print $1}' /proc/uptime)
      pct=$(awk -v t="$ticks" -v hz="$hz" -v s="$start" -v up="$up" 'BEGIN{el=up-s/hz; if(el<=0)el=1; printf "%.1f", 100*t/hz/el}')
      total=$(awk -v a="$total" -v b="$pct" 'BEGIN{printf "%.1f", a+b}')
      printf 'cpu %-20s %6s %% of one core\n' "${FTS_NAMES[$i]}" "$pct"
    fi
  done
  printf 'cpu %-20s %6s %% of one core\n' "whole suite" "$total"
} | tee -a "$REPORT/table1.txt" 2>/dev/null || true
fts_stop_all
if [ -f "$REPORT/table1.txt" ]; then
  echo "report: $REPORT (table1.txt, estimates.csv, report.json, *.png)" >&2
else
  echo "demo: no report was written (see $FTS_LOGS)" >&2; status=1
fi
[ "$signal_status" = 0 ] || status=$signal_status
exit $status
