# Shared functions of the fts_sensing launch scripts (sourced, not run). Each script parses its
# options with fts_parse_args, starts its nodes with fts_start and waits in fts_supervise.

set -euo pipefail

FTS_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

fts_usage() {
  cat <<'EOF'
Options (all optional):
  --ns NS             namespace of every node (default /fts)
  --domain ID         ROS_DOMAIN_ID (default: the environment's, else 0)
  --params FILE       extra params file for every node (YAML keyed node_name: ros__parameters:,
                      or /**:), applied after config/<node>.yaml
  --scenario FILE     scenario of scanner_driver (default: its built-in docking approach); a
                      <scenario>.params.yaml beside it is applied to every node (before --params)
  --logs DIR          log folder (default logs/<script>-<date>)
  --profile P         cargo profile of the binaries: release (default) or debug
  --no-build          do not build; fail if a binary is missing
  --duration S        stop the set after S seconds (default: run until Ctrl-C)
  -- ARGS...          extra --ros-args for every node (e.g. -- --log-level debug). They reach
                      every node, and a node refuses a parameter it does not have: give a
                      parameter with its node's name, -- -p obstacle_avoidance:voxel_size_m:=0.1
Relative paths are taken from the current directory.
One node exiting (or Ctrl-C) stops the whole set; a node that failed is named with the last
lines of its log. Exit status: 0 when the set ran to --duration (or its end), 1 when a node
failed, 2 for a bad option, 130 after Ctrl-C (SIGINT), 143 after SIGTERM.
EOF
}

fts_die() { echo "$(basename "$0"): error: $*" >&2; exit 2; }

# fts_value OPTION WHAT ARGS...: prints the value after OPTION (the first of ARGS), or fails
# with an error if it is missing or is itself an option.
fts_value() {
  local opt="$1" what="$2"; shift 2
  if [ $# -eq 0 ] || [ -z "$1" ] || [[ "$1" == --* ]]; then
    fts_die "$opt needs $what${1:+, not '$1'}"
  fi
  printf '%s' "$1"
}

# fts_abs PATH: PATH made absolute from the current directory (the nodes run in the repository).
fts_abs() {
  case "$1" in
    /*) printf '%s' "$1" ;;
    *) printf '%s/%s' "$PWD" "$1" ;;
  esac
}

fts_parse_args() {
  FTS_NS="/fts"; FTS_PARAMS=""; FTS_SCENARIO=""; FTS_PROFILE="release"; FTS_BUILD=1
  FTS_DURATION=""; FTS_EXTRA=(); FTS_LOGS=""
  while [ $# -gt 0 ]; do
    case "$1" in
      --ns) FTS_NS="$(fts_value "$1" "a namespace" "${@:2}")" || exit 2; shift 2 ;;
      --domain) ROS_DOMAIN_ID="$(fts_value "$1" "a domain id" "${@:2}")" || exit 2; export ROS_DOMAIN_ID; shift 2 ;;
      --params) FTS_PARAMS="$(fts_value "$1" "a file" "${@:2}")" || exit 2; shift 2 ;;
      --scenario) FTS_SCENARIO="$(fts_value "$1" "a file" "${@:2}")" || exit 2; shift 2 ;;
      --logs) FTS_LOGS="$(fts_value "$1" "a folder" "${@:2}")" || exit 2; shift 2 ;;
      --profile) FTS_PROFILE="$(fts_value "$1" "release or debug" "${@:2}")" || exit 2; shift 2 ;;
      --no-build) FTS_BUILD=0; shift ;;
      --duration) FTS_DURATION="$(fts_value "$1" "seconds" "${@:2}")" || exit 2; shift 2 ;;
      -h|--help) fts_usage; exit 0 ;;
      --) shift; FTS_EXTRA=("$@"); break ;;
      *) fts_die "unknown option '$1' (see --help)" ;;
    esac
  done
  case "$FTS_PROFILE" in release|debug) ;; *) fts_die "--profile must be release or debug, not '$FTS_PROFILE'" ;; esac
  [[ "$FTS_NS" == /* ]] || fts_die "--ns must be an absolute namespace (start with '/'), not '$FTS_NS'"
  if [ -n "${ROS_DOMAIN_ID:-}" ] && ! [[ "$ROS_DOMAIN_ID" =~ ^[0-9]+$ && $((10#$ROS_DOMAIN_ID)) -le 232 ]]; then
    fts_die "ROS_DOMAIN_ID='$ROS_DOMAIN_ID' is not a domain id (0..232)"
  fi
  [ -z "$FTS_PARAMS" ] || [ -f "$FTS_PARAMS" ] || fts_die "params file '$FTS_PARAMS' not found"
  [ -z "$FTS_SCENARIO" ] || [ -f "$FTS_SCENARIO" ] || fts_die "scenario file '$FTS_SCENARIO' not found"
  [ -z "$FTS_DURATION" ] || [[ "$FTS_DURATION" =~ ^[0-9]+([.][0-9]+)?$ ]] || fts_die "--duration must be seconds, not '$FTS_DURATION'"
  # The nodes run in the repository's root: paths given relative to here are made absolute.
  [ -z "$FTS_PARAMS" ] || FTS_PARAMS="$(fts_abs "$FTS_PARAMS")"
  [ -z "$FTS_SCENARIO" ] || FTS_SCENARIO="$(fts_abs "$FTS_SCENARIO")"
  [ -z "$FTS_LOGS" ] || FTS_LOGS="$(fts_abs "$FTS_LOGS")"
  FTS_LOGS="${FTS_LOGS:-$FTS_ROOT/logs/$(basename "$0" .sh)-$(date +%Y%m%d-%H%M%S)}"
  export ROS_DISTRO="${ROS_DISTRO:-kilted}"
}

fts_bin_dir() { echo "${CARGO_TARGET_DIR:-$FTS_ROOT/target}/$FTS_PROFILE"; }

fts_ensure_built() {
  local missing=() b
  for b in "$@"; do [ -x "$(fts_bin_dir)/$b" ] || missing+=("$b"); done
  if [ "$FTS_BUILD" = 1 ]; then
    command -v cargo >/dev/null || fts_die "cargo not found: install the Rust toolchain (https://rustup.rs)"
    local flag=(); [ "$FTS_PROFILE" = release ] && flag=(--release)
    local pkgs=(); for b in "$@"; do pkgs+=(--bin "$b"); done
    echo "building ${*} ($FTS_PROFILE)..." >&2
    (cd "$FTS_ROOT" && cargo build "${flag[@]}" "${pkgs[@]}" 2>&1 | grep -E "^(error|warning: unused)|Finished" >&2) \
      || fts_die "cargo build failed (run: cargo build ${flag[*]} in $FTS_ROOT)"
  elif [ ${#missing[@]} -gt 0 ]; then
    fts_die "not built: ${missing[*]} (run: cargo build --release, or drop --no-build)"
  fi
}

FTS_PIDS=(); FTS_NAMES=()

# fts_start NODE [extra --ros-args...]
fts_start() {
  local node="$1"; shift
  local args=(--ros-args -r "__ns:=$FTS_NS")
  [ -f "$FTS_ROOT/config/$node.yaml" ] && args+=(--params-file "$FTS_ROOT/config/$node.yaml")
  local sp; sp="$(fts_scenario_params)"
  [ -n "$sp" ] && args+=(--params-file "$sp")
  [ -n "$FTS_PARAMS" ] && args+=(--params-file "$FTS_PARAMS")
  args+=("$@" "${FTS_EXTRA[@]}")
  mkdir -p "$FTS_LOGS"
  (cd "$FTS_ROOT" && exec "$(fts_bin_dir)/$node" "${args[@]}") >"$FTS_LOGS/$node.log" 2>&1 &
  FTS_PIDS+=($!); FTS_NAMES+=("$node")
  echo "started $node (pid $!, log $FTS_LOGS/$node.log)" >&2
}

fts_stop_all() {
  local pid
  for pid in "${FTS_PIDS[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  local deadline=$((SECONDS + 5))
  for pid in "${FTS_PIDS[@]}"; do
    while kill -0 "$pid" 2>/dev/null && [ $SECONDS -lt $deadline ]; do sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  done
  wait 2>/dev/null || true
}

# Waits until a node exits (or Ctrl-C / the duration), stops the rest, reports the failure.
fts_supervise() {
  local stop_reason="" signal_status=0
  trap 'stop_reason="interrupted (SIGINT)"; signal_status=130' INT
  trap 'stop_reason="interrupted (SIGTERM)"; signal_status=143' TERM
  local t0=$SECONDS
  while [ -z "$stop_reason" ]; do
    local i
    for i in "${!FTS_PIDS[@]}"; do
      if ! kill -0 "${FTS_PIDS[$i]}" 2>/dev/null; then
        local rc=0; wait "${FTS_PIDS[$i]}" || rc=$?
        stop_reason="${FTS_NAMES[$i]} exited with status $rc"
        FTS_FAILED="${FTS_NAMES[$i]}"; FTS_FAILED_RC=$rc
        break
      fi
    done
    if [ -n "$FTS_DURATION" ] && awk "BEGIN{exit !($SECONDS - $t0 >= $FTS_DURATION)}"; then stop_reason="duration reached"; fi
    [ -n "$stop_reason" ] || sleep 0.2
  done
  trap - INT TERM
  echo "stopping the set: $stop_reason" >&2
  fts_stop_all
  if [ -n "${FTS_FAILED:-}" ]; then
    echo "---- last lines of $FTS_LOGS/$FTS_FAILED.log ----" >&2
    tail -n 15 "$FTS_LOGS/$FTS_FAILED.log" >&2 || true
    [ "${FTS_FAILED_RC:-1}" = 0 ] || return 1
  fi
  return "$signal_status"
}

# The scenario's own params file (<dir>/<stem>.params.yaml), if any.
fts_scenario_params() {
  [ -n "$FTS_SCENARIO" ] || return 0
  local f="${FTS_SCENARIO%.yaml}.params.yaml"
  if [ -f "$f" ]; then echo "$f"; fi
}

# fts_start_scanner: starts scanner_driver with the scenario of --scenario, if any (as one
# argument, so that a path with spaces stays whole).
fts_start_scanner() {
  if [ -n "$FTS_SCENARIO" ]; then
    fts_start scanner_driver -p "scenario_file:=$FTS_SCENARIO"
  else
    fts_start scanner_driver
  fi
}
